"""The forward vehicle model of docs/method.md section 3: forces in, accelerations out.

`body_accelerations` and `wheel_accelerations` are section 3.1 (bicycle model with lumped
wheel spin), `axle_accelerations` is section 3.2 (axle heave and roll). The estimator inverts
these equations (`truck_contact_forces.reconstruction`); the paper's scenario of the plant
(`truck_plant.prescribed_forces`) generates its signals with them, and the tests check that
the reconstruction inverts them. Floats or numpy arrays (broadcast), SI units.
"""

from __future__ import annotations

import math

import numpy as np

from .algebra import fmax, select
from .constants import GRAVITY
from .vehicle import VehicleParameters


def sin_cos(angle):
    """(sin, cos) of a float with `math` (fast in the per-step path) or of an array with numpy."""
    if isinstance(angle, float):
        return math.sin(angle), math.cos(angle)
    return np.sin(angle), np.cos(angle)


def front_axle_lateral_force(delta, F_x_f, F_y_f):
    """Front axle force along the body y axis, F_x_f sin(delta) + F_y_f cos(delta) [N] (section 3.1)."""
    s, c = sin_cos(delta)
    return F_x_f * s + F_y_f * c


def twin_scrub_moment(slip_stiffness, load, spacing, yaw_rate, speed):
    """Section 3.1: the yaw moment [N.m] of an axle's twin tyres, `spacing` [m] apart on one hub: they roll at
    one speed while their contacts move at v -+ r s / 2, so each pair's longitudinal forces differ by its slip
    stiffness times r s / v, -(C_x / F_z) F_z s^2 r / (4 v) for the axle: C_x / F_z `slip_stiffness` [-], the
    axle's load F_z [N], the yaw rate r [rad/s], the speed v > 0 [m/s]."""
    return -(slip_stiffness * load) * (spacing * spacing) * yaw_rate / (4.0 * speed)


def wheel_difference_moment(f_rr, l_t_f, l_t_r, delta, F_y_f, F_z_fl, F_z_fr, F_z_rl, F_z_rr):
    """Section 3.1: the yaw moment [N.m] of the left and right wheels' unequal forces, at the wheel loads F_z_fl,
    F_z_fr, F_z_rl, F_z_rr [N]. The axles' torques are shared evenly between their wheels, so each wheel's
    longitudinal force differs from its axle's mean by its own rolling resistance, -f_rr F_z (f_rr [-]), at
    -+ l_t (l_t_f, l_t_r [m]) from the centre line; and the steered front wheels (delta [rad]), whose lateral
    forces share F_y_f [N] in proportion to their loads, turn the difference of those forces by sin(delta)
    into the body's x at -+ l_t_f:

        f_rr (l_t_f cos(delta) (F_z_fl - F_z_fr) + l_t_r (F_z_rl - F_z_rr))
        + l_t_f sin(delta) F_y_f (F_z_fl - F_z_fr) / (F_z_fl + F_z_fr)

    (0 from the steering term without a front load). In a turn the outer wheels carry more: the moment is
    against the turn."""
    s, c = sin_cos(delta)
    front_load = F_z_fl + F_z_fr  # N
    rolling = f_rr * ((l_t_f * c) * (F_z_fl - F_z_fr) + l_t_r * (F_z_rl - F_z_rr))
    steering = select(front_load > 0.0, (l_t_f * s) * F_y_f * (F_z_fl - F_z_fr) / fmax(front_load, 1.0), 0.0)
    return rolling + steering


def body_accelerations(p: VehicleParameters, delta, F_x_f, F_x_r, F_y_f, F_y_r, yaw_moment=0.0):
    """Section 3.1: (a_x [m/s2], a_y [m/s2], yaw acceleration [rad/s2]) from the axle forces [N] and the tyres'
    yaw moment besides theirs [N.m] (`twin_scrub_moment`, `wheel_difference_moment`)."""
    s, c = sin_cos(delta)
    front_x = F_x_f * c - F_y_f * s   # front axle force in body x [N]
    front_y = F_x_f * s + F_y_f * c   # front axle force in body y [N]
    a_x = (F_x_r + front_x) / p.m
    a_y = (F_y_r + front_y) / p.m
    yaw_acceleration = (p.l_f * front_y - p.l_r * F_y_r + yaw_moment) / p.I_z
    return a_x, a_y, yaw_acceleration


def wheel_accelerations(p: VehicleParameters, T_f, T_r, F_x_f, F_x_r, F_z_f=0.0, F_z_r=0.0):
    """Section 3.1 wheel spin: (domega_f/dt, domega_r/dt) [rad/s2] from torques [N.m] and forces [N],
    with the rolling-resistance moment f_rr F_z r_w of the axle loads F_z [N] (0 by default)."""
    return ((T_f - p.r_w_f * (F_x_f + p.f_rr * F_z_f)) / p.I_w_f,
            (T_r - p.r_w_r * (F_x_r + p.f_rr * F_z_r)) / p.I_w_r)


def axle_accelerations(m_a, I_a, l_t, l_s, h_rc, h_a, F_z_l, F_z_r, F_s_l, F_s_r, F_y, a_y=0.0,
                       roll_stiffness_ratio=0.0):
    """Section 3.2, one axle: (heave acceleration a_z [m/s2], roll acceleration a_phi [rad/s2]).

        m_a (g + a_z) = F_z_l + F_z_r - F_s_l - F_s_r
        (I_a + m_a d^2) a_phi = l_t (F_z_l - F_z_r) + h_rc F_y - d m_a a_y - l_s (1 + q) (F_s_l - F_s_r)

    Wheel loads F_z and spring forces F_s [N] (springs positive in compression), the axle's
    lateral force F_y [N] in the axle frame, the body's lateral acceleration a_y [m/s2];
    masses kg, inertia kg.m2, lengths m. Beyond the paper (both zero in its model): the roll
    centre at h_rc instead of the axle CG h_a, d = h_rc - h_a above it, about which the axle rolls and
    through which it passes F_y less its own lateral inertia m_a (a_y + d a_phi) to the body (I_a is about
    the axle's CG), and the anti-roll bar of q times the springs' roll
    stiffness, whose moment the spring force difference measures.
    """
    a_z = (F_z_l + F_z_r - F_s_l - F_s_r) / m_a - GRAVITY
    d = h_rc - h_a  # m
    a_phi = (l_t * (F_z_l - F_z_r) + h_rc * F_y - d * m_a * a_y
             - l_s * (1.0 + roll_stiffness_ratio) * (F_s_l - F_s_r)) / (I_a + m_a * d * d)
    return a_z, a_phi


def payload_changed_body(m, l_f, I_z, mass_change, x, gyration_radius):
    """Section 5.5: (m, l_f, I_z) of the body after adding `mass_change` [kg] (< 0: removing it)
    with its CG `x` [m] behind the front axle and its own yaw radius of gyration [m].

    m' = m + dm, l_f' = l_f + dm (x - l_f) / m', I_z' = I_z + dm (k^2 + m (x - l_f)^2 / m')
    (parallel-axis theorem; removing is the exact inverse of adding). Lengths m, inertia kg.m2.
    """
    m_new = m + mass_change
    offset = x - l_f  # m, the payload's CG ahead (< 0) or behind the body's
    return (m_new, l_f + mass_change * offset / m_new,
            I_z + mass_change * (gyration_radius * gyration_radius + m * offset * offset / m_new))


def payload_changed_pitch_inertia(I_y, I_z, I_z_new):
    """Section 5.7: the sprung body's pitch inertia [kg.m2] after a payload change that took the yaw inertia from
    I_z to I_z_new [kg.m2]: I_y + (I_z_new - I_z), a payload's pitch and yaw inertia growing alike (both from its
    length and its distance to the CG)."""
    return I_y + (I_z_new - I_z)
