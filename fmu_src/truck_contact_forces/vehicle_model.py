"""The estimator's vehicle model, SPEC 3: the forward equations the estimator inverts.

`body_accelerations` and `wheel_accelerations` are SPEC 3.1 (bicycle model with lumped
wheel spin), `axle_roll_residual` and `axle_vertical_residual` are the two Newton equations
of SPEC 3.2. They serve the paper's scenario (signals generated from this model with
injected forces, SPEC 7) and the tests that check that `reconstruction` inverts them.
All functions take floats or numpy arrays (broadcast), SI units.
"""

from __future__ import annotations

import math

import numpy as np

from .parameters import VehicleParameters

GRAVITY = 9.81  # m/s2, SPEC 3.2


def sin_cos(angle):
    """(sin, cos) of a float with `math` (fast in the per-step path) or of an array with numpy."""
    if isinstance(angle, float):
        return math.sin(angle), math.cos(angle)
    return np.sin(angle), np.cos(angle)


def body_accelerations(p: VehicleParameters, delta, F_x_f, F_x_r, F_y_f, F_y_r):
    """SPEC 3.1: (a_x [m/s2], a_y [m/s2], yaw acceleration [rad/s2]) from the axle forces [N]."""
    s, c = sin_cos(delta)
    front_x = F_x_f * c - F_y_f * s   # front axle force in body x [N]
    front_y = F_x_f * s + F_y_f * c   # front axle force in body y [N]
    a_x = (F_x_r + front_x) / p.m
    a_y = (F_y_r + front_y) / p.m
    yaw_acceleration = (p.l_f * front_y - p.l_r * F_y_r) / p.I_z
    return a_x, a_y, yaw_acceleration


def wheel_accelerations(p: VehicleParameters, T_f, T_r, F_x_f, F_x_r, F_z_f=0.0, F_z_r=0.0):
    """SPEC 3.1 wheel spin: (domega_f/dt, domega_r/dt) [rad/s2] from torques [N.m] and forces [N],
    with the rolling-resistance moment f_rr F_z r_w of the axle loads F_z [N] (0 by default)."""
    return ((T_f - p.r_w_f * (F_x_f + p.f_rr * F_z_f)) / p.I_w_f,
            (T_r - p.r_w_r * (F_x_r + p.f_rr * F_z_r)) / p.I_w_r)


def axle_vertical_residual(m_a, F_z_l, F_z_r, F_s_l, F_s_r, a_z, g: float = GRAVITY):
    """SPEC 3.2 heave balance F_z_l + F_z_r - F_s_l - F_s_r - m_a (g + a_z) [N]; zero if satisfied."""
    return F_z_l + F_z_r - F_s_l - F_s_r - m_a * (g + a_z)


def axle_roll_residual(I_a, l_t, l_s, h_rc, F_z_l, F_z_r, F_s_l, F_s_r, F_y, a_phi, roll_stiffness_ratio=0.0,
                       m_a=0.0, a_y=0.0, h_a=None):
    """SPEC 3.2 roll balance [N.m], zero if satisfied: l_t (F_z_l - F_z_r) + h_rc F_y
    - (h_rc - h_a) m_a a_y - l_s (1 + q) (F_s_l - F_s_r) - I_a a_phi.

    q: anti-roll bar over spring roll stiffness; the m_a a_y term: the axle's own lateral
    inertia when the roll centre is not at its CG (see reconstruction.axle_vertical_forces).
    """
    h_a = h_rc if h_a is None else h_a
    return (l_t * (F_z_l - F_z_r) + h_rc * F_y - (h_rc - h_a) * m_a * a_y
            - l_s * (1.0 + roll_stiffness_ratio) * (F_s_l - F_s_r) - I_a * a_phi)
