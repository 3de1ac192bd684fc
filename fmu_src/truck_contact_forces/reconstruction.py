"""Reconstruction of the contact forces from the derivative estimates, docs/method.md sections 5 and 3.2.

Longitudinal forces from the wheel equations (paper (18) with the physical,
traction-positive sign of section 3.1); lateral forces in the `paper` mode (paper (19), from
the a_x and yaw equations, singular at delta = 0) or the `lateral` mode (default, from the
a_y and yaw equations, determinant -(l_f + l_r) cos(delta)); vertical wheel forces from the
axle model of section 3.2 with the roll-centre height h_rc. Floats or numpy arrays, SI units.
"""

from __future__ import annotations

from truck_contract.constants import GRAVITY
from truck_contract.vehicle import VehicleParameters
from truck_contract.vehicle_model import sin_cos


def axle_loads(p: VehicleParameters, F_s_fl, F_s_fr, F_s_rl, F_s_rr, a_z_f, a_z_r, damper_sum_f=0.0,
               damper_sum_r=0.0):
    """Section 3.2's sums, first in section 5.1: the axle loads (F_z_f, F_z_r) [N] from the spring forces
    [N], the axles' heave accelerations [m/s2] and the dampers' heave forces [N] (section 5.7):
    F_z = F_s_l + F_s_r + F_d_sum + m_a (g + a_z). They need no lateral force."""
    return ((F_s_fl + F_s_fr + damper_sum_f) + p.m_a_f * (GRAVITY + a_z_f),
            (F_s_rl + F_s_rr + damper_sum_r) + p.m_a_r * (GRAVITY + a_z_r))


def longitudinal_forces(p: VehicleParameters, T_f, T_r, omega_f_dot, omega_r_dot, F_z_f=0.0, F_z_r=0.0):
    """Section 5.1: F_x = (T - I_w domega/dt) / r_w - f_rr F_z per axle [N], torques [N.m], rad/s2.

    Beyond the paper: the rolling-resistance moment f_rr F_z r_w of a rolling tyre acts on
    the wheel, not on the contact force; with the axle load F_z [N] and `p.f_rr` it is taken
    off (f_rr = 0, the default, is the paper's wheel equation).
    """
    return ((T_f - p.I_w_f * omega_f_dot) / p.r_w_f - p.f_rr * F_z_f,
            (T_r - p.I_w_r * omega_r_dot) / p.r_w_r - p.f_rr * F_z_r)


def axle_roll_lateral_force(m_a, h_rc, h_a, a_phi):
    """Section 5.2: the lateral inertial force [N] of an axle rolling at a_phi [rad/s2] about its roll centre
    h_rc [m], its CG of mass m_a [kg] at h_a [m]: m_a (h_rc - h_a) a_phi (the CG moves sideways by
    (h_rc - h_a) phi_a)."""
    return m_a * (h_rc - h_a) * a_phi


def lateral_forces_lateral_mode(p: VehicleParameters, delta, F_x_f, a_y, yaw_acceleration, roll_force=0.0,
                                axle_roll_forces=(0.0, 0.0), yaw_moment=0.0):
    """Section 5.2 `lateral` mode: (F_y_f, F_y_r) [N] from the a_y [m/s2] and yaw [rad/s2] equations.

    `p` gives m, I_z, l_f, l_r: the vehicle parameters, or the payload adaptation's values (section 5.5).
    `roll_force` [N]: m_u h_s d2phi/dt2, what the axles' lateral inertia differs from m a_y when the body
    rolls (the accelerometer on the body reads its roll acceleration, the axles do not; section 5.2).
    `axle_roll_forces` (front, rear) [N]: what each axle's own roll about its roll centre adds to its lateral
    inertia (`axle_roll_lateral_force`), at the axle's position. `yaw_moment` [N.m]: the tyres' yaw moment
    besides that of the axles' lateral forces (`vehicle_model.twin_scrub_moment`,
    `vehicle_model.wheel_difference_moment`).
    """
    s, c = sin_cos(delta)
    front_x_lateral = F_x_f * s                  # body-y part of the front longitudinal force [N]
    e_f, e_r = axle_roll_forces
    A = (p.m * a_y + roll_force + e_f + e_r) - front_x_lateral  # = F_y_r + F_y_f cos(delta) [N]
    # = l_f F_y_f cos(delta) - l_r F_y_r [N.m]
    B = (p.I_z * yaw_acceleration - yaw_moment) + (p.l_f * e_f - p.l_r * e_r) - p.l_f * front_x_lateral
    L = p.l_f + p.l_r
    return (p.l_r * A + B) / (L * c), (p.l_f * A - B) / L


def lateral_forces_paper_mode(p: VehicleParameters, delta, F_x_f, F_x_r, a_x, yaw_acceleration, yaw_moment=0.0):
    """Section 5.2 `paper` mode (paper (19), corrected signs): (F_y_f, F_y_r) [N]; needs delta != 0.

    `p` gives m, I_z, l_f, l_r, and `yaw_moment` [N.m] is the tyres' yaw moment besides that of the axles'
    lateral forces, as in `lateral_forces_lateral_mode`.
    """
    s, c = sin_cos(delta)
    F_y_f = (F_x_r + F_x_f * c - p.m * a_x) / s
    F_y_r = (p.l_f * (F_x_f * s + F_y_f * c) - (p.I_z * yaw_acceleration - yaw_moment)) / p.l_r
    return F_y_f, F_y_r


def axle_vertical_forces(m_a, I_a, l_t, l_s, h_rc, F_s_l, F_s_r, a_z, a_phi, F_y, roll_stiffness_ratio=0.0,
                         a_y=0.0, h_a=None, damper_difference=0.0, damper_sum=0.0):
    """section 3.2: wheel loads (F_z_l, F_z_r) [N] of one axle.

    S = F_s_l + F_s_r + F_d_sum + m_a (g + a_z),
    D = ((I_a + m_a d^2) a_phi + l_s ((1 + q) (F_s_l - F_s_r) + F_d) - h_rc F_y + d m_a a_y) / l_t,
    d = h_rc - h_a,
    F_z_l = (S + D) / 2, F_z_r = (S - D) / 2. Masses kg, inertia kg.m2, lengths m, forces N,
    a_z, a_y m/s2, a_phi rad/s2; F_y is the axle's lateral force in the axle frame.

    Beyond the paper, both zero in its model:
    - roll centre at h_rc != h_a (section 3.2): the axle rolls about its joint at h_rc, d above its CG,
      and passes F_y less its own lateral inertia m_a (a_y + d a_phi) to the body there, so the lateral
      roll moment on the axle is h_rc F_y - d m_a (a_y + d a_phi) (I_a is about the axle's CG); `h_a`
      defaults to h_rc (no correction);
    - anti-roll bar (the paper's assumption 4) of roll stiffness q times the springs'
      (q = k_arb / (2 k_s l_s^2)): its moment k_arb (phi_body - phi_axle) reaches no pressure
      sensor, but the spring force difference measures the same relative roll,
      F_s_l - F_s_r = -2 k_s l_s (phi_body - phi_axle), so the moment is -q l_s (F_s_l - F_s_r);
    - dampers at the spring line: `damper_difference` F_d [N] is their left minus right force and
      `damper_sum` F_d_sum [N] their left plus right force (section 3.2; the estimator's from the spring
      tracking, section 5.6).
    """
    h_a = h_rc if h_a is None else h_a
    S = (F_s_l + F_s_r + damper_sum) + m_a * (GRAVITY + a_z)
    d = h_rc - h_a  # m
    D = ((I_a + m_a * d * d) * a_phi + l_s * ((1.0 + roll_stiffness_ratio) * (F_s_l - F_s_r) + damper_difference)
         - h_rc * F_y + d * m_a * a_y) / l_t
    return 0.5 * (S + D), 0.5 * (S - D)
