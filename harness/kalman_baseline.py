"""A Kalman-filter baseline beside the sliding-mode estimator, docs/method.md section 7.5.

The force-estimation literature's usual approach: the unknown in-plane forces are random-walk
states of a linear Kalman filter on the estimator's own model (section 3.1). States
x = (r, omega_f, omega_r, F_x_f, F_x_r, F_y_f, F_y_r) [rad/s, rad/s, rad/s, N, N, N, N];

    dr/dt       = (l_f (F_x_f sin(delta) + F_y_f cos(delta)) - l_r F_y_r) / I_z
    domega_f/dt = (T_f - r_w_f F_x_f - f_rr F_z_f r_w_f) / I_w_f        (and the rear)
    dF/dt       = white noise of intensity `force_intensity` [N^2/s] per force

measured: r, omega_f, omega_r and the accelerations
a_y = (F_x_f sin(delta) + F_y_f cos(delta) + F_y_r) / m, a_x = (F_x_f cos(delta) - F_y_f sin(delta) + F_x_r) / m,
each with the standard deviation of `measurement_sigma` (the sensor noise and the model's error).
The model is linear in the state for given delta, T and F_z (from the springs, as in section 3.2),
so the filter is linear and time-varying; the transition over a step h is I + A h + (A h)^2 / 2.
The vertical forces follow from the axle model of section 3.2 with its lateral forces. Not part
of the FMUs: a harness-side reference, run on the signals a co-simulation recorded.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from truck_contact_forces.reconstruction import axle_vertical_forces
from truck_contract.constants import GRAVITY
from truck_contract.signals import FORCE_NAMES, INPUT_NAMES
from truck_contract.vehicle import VehicleParameters

FORCE_INTENSITY = (1e8, 1e8, 3e7, 3e7)
"""Random-walk intensity of F_x_f, F_x_r, F_y_f, F_y_r [N^2/s]: tuned on the reference plant."""
MEASUREMENT_SIGMA = (0.002, 0.003, 0.003, 0.05, 0.1)
"""Standard deviation of r, omega_f, omega_r [rad/s] and a_y, a_x [m/s2]: the sensor noise (section 8)
and the model's error (the accelerometer at the sprung CG, section 9.6)."""
INITIAL_FORCE_SIGMA = 1e4  # N
_COLUMN = {name: i for i, name in enumerate(INPUT_NAMES)}


def kalman_baseline(vehicle: VehicleParameters, times, inputs, force_intensity=FORCE_INTENSITY,
                    measurement_sigma=MEASUREMENT_SIGMA) -> dict[str, np.ndarray]:
    """Estimate the eight forces [N] from `inputs` (n, 16; order of signals.INPUTS) at `times` [s]."""
    v = vehicle
    times, u = np.asarray(times, float), np.asarray(inputs, float)
    column = lambda name: u[:, _COLUMN[name]]
    x = np.zeros(7)
    x[:3] = column("yaw_rate")[0], column("omega_f")[0], column("omega_r")[0]
    P = np.diag([measurement_sigma[0] ** 2, measurement_sigma[1] ** 2, measurement_sigma[2] ** 2]
                + [INITIAL_FORCE_SIGMA ** 2] * 4)
    R = np.diag(np.square(measurement_sigma))
    Q_rate = np.diag([0.0, 0.0, 0.0, *force_intensity])  # per second
    in_plane = np.empty((times.size, 4))
    for k in range(times.size):
        row = u[k]
        s, c = math.sin(row[_COLUMN["delta"]]), math.cos(row[_COLUMN["delta"]])
        if k > 0:
            h = times[k] - times[k - 1]
            F_z_f = row[_COLUMN["F_s_fl"]] + row[_COLUMN["F_s_fr"]] + v.m_a_f * GRAVITY  # N, section 3.2
            F_z_r = row[_COLUMN["F_s_rl"]] + row[_COLUMN["F_s_rr"]] + v.m_a_r * GRAVITY
            A = np.zeros((7, 7))
            A[0, 3], A[0, 5], A[0, 6] = v.l_f * s / v.I_z, v.l_f * c / v.I_z, -v.l_r / v.I_z
            A[1, 3], A[2, 4] = -v.r_w_f / v.I_w_f, -v.r_w_r / v.I_w_r
            b = np.zeros(7)
            b[1] = (row[_COLUMN["T_f"]] - v.f_rr * F_z_f * v.r_w_f) / v.I_w_f
            b[2] = (row[_COLUMN["T_r"]] - v.f_rr * F_z_r * v.r_w_r) / v.I_w_r
            Ah = A * h
            F = np.eye(7) + Ah + 0.5 * Ah @ Ah
            x = F @ x + h * b
            P = F @ P @ F.T + Q_rate * h
        H = np.zeros((5, 7))
        H[0, 0] = H[1, 1] = H[2, 2] = 1.0
        H[3, 3], H[3, 5], H[3, 6] = s / v.m, c / v.m, 1.0 / v.m
        H[4, 3], H[4, 5], H[4, 4] = c / v.m, -s / v.m, 1.0 / v.m
        z = row[[_COLUMN["yaw_rate"], _COLUMN["omega_f"], _COLUMN["omega_r"], _COLUMN["a_y"], _COLUMN["a_x"]]]
        S = H @ P @ H.T + R
        K = np.linalg.solve(S, H @ P).T  # P H^T S^-1 (S and P symmetric)
        x = x + K @ (z - H @ x)
        P = P - K @ H @ P
        in_plane[k] = x[3:]
    out = {name: in_plane[:, i] for i, name in enumerate(FORCE_NAMES[:4])}
    delta = column("delta")
    front_lateral = out["F_x_f"] * np.sin(delta) + out["F_y_f"] * np.cos(delta)
    out["F_z_fl"], out["F_z_fr"] = axle_vertical_forces(
        v.m_a_f, v.I_a_f, v.l_t_f, v.l_s_f, v.h_rc_f, column("F_s_fl"), column("F_s_fr"), column("a_z_f"),
        column("a_phi_f"), front_lateral, v.roll_stiffness_ratio_f, column("a_y"), v.h_a_f)
    out["F_z_rl"], out["F_z_rr"] = axle_vertical_forces(
        v.m_a_r, v.I_a_r, v.l_t_r, v.l_s_r, v.h_rc_r, column("F_s_rl"), column("F_s_rr"), column("a_z_r"),
        column("a_phi_r"), out["F_y_r"], v.roll_stiffness_ratio_r, column("a_y"), v.h_a_r)
    return out


def baseline_estimates(frame: pd.DataFrame, vehicle: VehicleParameters) -> pd.DataFrame:
    """The baseline's forces on a co-simulation's recorded signals, with `time` (as `cosim.estimates_of`)."""
    forces = kalman_baseline(vehicle, frame["time"].to_numpy(), frame[list(INPUT_NAMES)].to_numpy())
    out = pd.DataFrame({name: forces[name] for name in FORCE_NAMES})
    out.insert(0, "time", frame["time"].to_numpy())
    return out
