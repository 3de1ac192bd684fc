"""The plant's `prescribed_forces` mode: the paper's set-up (docs/method.md section 7.1), a
constant-steer curve with forces injected into the estimator's model.

The plant is the estimator's model (section 3), noise-free: smooth force histories are
injected as unknown inputs and the measured signals follow from the forward equations of
`truck_contract.vehicle_model`. Nothing of the estimator is used: a reference that shared the
inverse equations under test could only agree with them. Every history is a constant plus
sinusoids (`Harmonics`), so the model is integrated in closed form: the samples satisfy the
model to round-off, at any sample rate, with no integrator error.

- Steering: constant road-wheel angle `delta` for the whole run (the paper's curve).
- Injected in-plane forces: F_x_f, F_x_r, F_y_f and the oscillating part of F_y_r; the mean of
  F_y_r balances the mean yaw moment, so that the yaw rate stays bounded (a steady curve).
- Body (section 3.1, forward): a_x, a_y and the yaw acceleration from the forces; the yaw rate
  and the speed are their integrals.
- Wheels: rolling without slip at the integrated speed, omega = v / r_w; the torques are the
  driver's commands that keep them so, T = r_w (F_x + f_rr F_z) + I_w domega/dt.
- Axles: air-spring forces with the static load, the lateral load transfer of the sprung mass
  and a ride oscillation; injected wheel loads, which carry the springs and the axle's weight,
  the quasi-static roll moment of the springs and of the lateral force at the roll centre, and
  the dynamic tyre forces of the road; the axle heave and roll accelerations follow from the
  forward axle equations (section 3.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from truck_contract.constants import GRAVITY
from truck_contract.signals import FORCE_NAMES
from truck_contract.vehicle import VehicleParameters, load_vehicle_parameters
from truck_contract.vehicle_model import (axle_accelerations, body_accelerations, front_axle_lateral_force,
                                          twin_scrub_moment)


RIDE_SIGN_REAR = -0.8  # -, the rear springs' share of the ride oscillation, against the front's (1)


@dataclass(frozen=True)
class Harmonics:
    """c0 + sum_i a_i sin(2 pi f_i t + phi_i): value, time derivative and integral from 0."""

    c0: float = 0.0
    terms: tuple[tuple[float, float, float], ...] = ()  # (amplitude [unit], frequency [Hz], phase [rad])

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        return self.c0 + sum(a * np.sin(2 * np.pi * f * t + ph) for a, f, ph in self.terms)

    def derivative(self, t):
        t = np.asarray(t, dtype=float)
        return 0.0 * t + sum(a * 2 * np.pi * f * np.cos(2 * np.pi * f * t + ph) for a, f, ph in self.terms)

    def integral(self, t):
        """Integral from 0 to t."""
        t = np.asarray(t, dtype=float)
        return self.c0 * t + sum(a / (2 * np.pi * f) * (np.cos(ph) - np.cos(2 * np.pi * f * t + ph))
                                 for a, f, ph in self.terms)

    def scaled(self, k: float) -> "Harmonics":
        return Harmonics(k * self.c0, tuple((k * a, f, ph) for a, f, ph in self.terms))

    def __add__(self, other: "Harmonics") -> "Harmonics":
        return Harmonics(self.c0 + other.c0, self.terms + other.terms)


@dataclass(frozen=True)
class PaperScenario:
    """Parameters of the constant-steer curve. Defaults: the mining truck, as in the paper."""

    vehicle: str = "mining_truck_76t"
    duration: float = 15.0          # s, as the paper's figures
    delta: float = 0.02             # rad, constant road-wheel angle (radius about 215 m)
    speed0: float = 8.0             # m/s, initial speed
    yaw_rate0: float = 0.037        # rad/s, initial yaw rate (8 m/s on about 215 m)
    # Injected forces [N]: a traction-driven rear axle, a rolling front axle, cornering forces.
    F_x_f: Harmonics = Harmonics(-3.0e3, ((2.0e3, 0.25, 0.5), (8.0e2, 0.9, 1.3)))
    F_x_r: Harmonics = Harmonics(1.2e4, ((8.0e3, 0.15, 0.0), (3.0e3, 0.6, 1.0)))
    F_y_f: Harmonics = Harmonics(1.4e4, ((5.0e3, 0.3, 0.0), (1.5e3, 1.1, 2.0)))
    F_y_r_oscillation: Harmonics = Harmonics(0.0, ((6.0e3, 0.2, 2.0), (1.0e3, 0.8, 0.3)))
    # Axles: ride oscillation of the air-spring forces [N]; dynamic tyre forces of the road, per
    # unit axle mass (heave, N/kg = m/s2) and per unit axle roll inertia (roll, N.m/(kg.m2) = rad/s2).
    spring_ride: Harmonics = Harmonics(0.0, ((6.0e3, 1.4, 0.0), (2.0e3, 2.3, 1.0)))
    tyre_heave_front: Harmonics = Harmonics(0.0, ((0.6, 1.4, 0.3), (0.4, 9.0, 0.0)))
    tyre_heave_rear: Harmonics = Harmonics(0.0, ((0.5, 1.6, 1.1), (0.4, 8.0, 0.7)))
    tyre_roll_front: Harmonics = Harmonics(0.0, ((0.3, 1.2, 0.0), (0.2, 7.0, 0.5)))
    tyre_roll_rear: Harmonics = Harmonics(0.0, ((0.25, 1.0, 0.9), (0.2, 6.5, 0.2)))
    roll_arm: float = 1.6           # m, height of the sprung CG above the spring line (load transfer)


def generate(scenario: PaperScenario = PaperScenario(), sample_period: float = 1e-3,
             vehicle: VehicleParameters | None = None) -> pd.DataFrame:
    """Sample the scenario every `sample_period` seconds.

    Returns a DataFrame: `time` [s], the 16 estimator inputs (section 6.1), the true forces
    `<force>_true` [N], the true derivatives of the measured velocities [rad/s2] and the speed
    [m/s], all in SI units.
    """
    n = int(round(scenario.duration / sample_period))
    return pd.DataFrame(evaluate(scenario, np.arange(n + 1) * sample_period, vehicle))


def evaluate(scenario: PaperScenario, t, vehicle: VehicleParameters | None = None) -> dict[str, np.ndarray]:
    """The scenario's signals at the times `t` [s] (array): a dict of arrays by column name."""
    p = vehicle if vehicle is not None else load_vehicle_parameters(scenario.vehicle)
    t = np.asarray(t, dtype=float)
    c, s = np.cos(scenario.delta), np.sin(scenario.delta)

    # Mean of F_y_r that cancels the mean yaw moment (section 3.1 yaw equation).
    front_y_mean = scenario.F_x_f.c0 * s + scenario.F_y_f.c0 * c
    F_y_r = Harmonics(p.l_f * front_y_mean / p.l_r) + scenario.F_y_r_oscillation

    # Body equations are linear in the forces at constant delta: combine the harmonics.
    a_x_h = (scenario.F_x_r + scenario.F_x_f.scaled(c) + scenario.F_y_f.scaled(-s)).scaled(1.0 / p.m)
    front_y_h = scenario.F_x_f.scaled(s) + scenario.F_y_f.scaled(c)
    yaw_acc_h = (front_y_h.scaled(p.l_f) + F_y_r.scaled(-p.l_r)).scaled(1.0 / p.I_z)

    F_x_f, F_x_r, F_y_f, F_y_r_t = scenario.F_x_f(t), scenario.F_x_r(t), scenario.F_y_f(t), F_y_r(t)
    yaw_rate = scenario.yaw_rate0 + yaw_acc_h.integral(t)
    speed = scenario.speed0 + a_x_h.integral(t)
    omega_f, omega_r = speed / p.r_w_f, speed / p.r_w_r

    # The rear twin tyres' scrub moment on the rear axle's load (the springs' sum below, which the lateral load
    # transfer does not change, and the axle's weight and heave): F_y_r carries it, so that the yaw acceleration
    # keeps its harmonics (section 3.1)
    rear_load = p.m * GRAVITY * (1.0 - p.front_axle_share) + 2.0 * RIDE_SIGN_REAR * scenario.spring_ride(t) \
        + p.m_a_r * scenario.tyre_heave_rear(t)  # N
    twins = twin_scrub_moment(p.tyre_slip_stiffness_r, rear_load, p.twin_spacing_r, yaw_rate, speed)  # N.m
    F_y_r_t = F_y_r_t + twins / p.l_r
    a_x, a_y, yaw_acc = body_accelerations(p, scenario.delta, F_x_f, F_x_r, F_y_f, F_y_r_t, twins)

    # Air springs: static sprung load per side, lateral load transfer of the sprung mass (outer
    # = right in a left turn), ride oscillation.
    def springs(axle_share, m_a, l_s, ride_sign):
        static = (p.m * GRAVITY * axle_share - m_a * GRAVITY) / 2.0
        transfer = (p.m * axle_share - m_a) * a_y * scenario.roll_arm / (2.0 * l_s)
        ride = ride_sign * scenario.spring_ride(t)
        return static - transfer + ride, static + transfer + ride

    # Injected wheel loads: quasi-static balance of the axle plus the road's dynamic tyre forces.
    def wheel_loads(m_a, I_a, l_t, l_s, h_rc, q, F_s_l, F_s_r, F_y, heave, roll):
        total = F_s_l + F_s_r + m_a * GRAVITY + m_a * heave(t)
        difference = (l_s * (1.0 + q) * (F_s_l - F_s_r) - h_rc * F_y + I_a * roll(t)) / l_t
        return 0.5 * (total + difference), 0.5 * (total - difference)

    front_share = p.front_axle_share
    F_s_fl, F_s_fr = springs(front_share, p.m_a_f, p.l_s_f, 1.0)
    F_s_rl, F_s_rr = springs(1.0 - front_share, p.m_a_r, p.l_s_r, RIDE_SIGN_REAR)
    F_y_front_axle = front_axle_lateral_force(scenario.delta, F_x_f, F_y_f)
    F_z_fl, F_z_fr = wheel_loads(p.m_a_f, p.I_a_f, p.l_t_f, p.l_s_f, p.h_rc_f, p.roll_stiffness_ratio_f,
                                 F_s_fl, F_s_fr, F_y_front_axle, scenario.tyre_heave_front, scenario.tyre_roll_front)
    F_z_rl, F_z_rr = wheel_loads(p.m_a_r, p.I_a_r, p.l_t_r, p.l_s_r, p.h_rc_r, p.roll_stiffness_ratio_r,
                                 F_s_rl, F_s_rr, F_y_r_t, scenario.tyre_heave_rear, scenario.tyre_roll_rear)
    # what the axle accelerometers measure: the forward axle equations (section 3.2)
    a_z_f, a_phi_f = axle_accelerations(p.m_a_f, p.I_a_f, p.l_t_f, p.l_s_f, p.h_rc_f, p.h_a_f, F_z_fl, F_z_fr,
                                        F_s_fl, F_s_fr, F_y_front_axle, a_y, p.roll_stiffness_ratio_f)
    a_z_r, a_phi_r = axle_accelerations(p.m_a_r, p.I_a_r, p.l_t_r, p.l_s_r, p.h_rc_r, p.h_a_r, F_z_rl, F_z_rr,
                                        F_s_rl, F_s_rr, F_y_r_t, a_y, p.roll_stiffness_ratio_r)
    # torques that make the wheel equations (with rolling resistance f_rr F_z r_w) hold
    T_f = p.r_w_f * (F_x_f + p.f_rr * (F_z_fl + F_z_fr)) + p.I_w_f * a_x / p.r_w_f
    T_r = p.r_w_r * (F_x_r + p.f_rr * (F_z_rl + F_z_rr)) + p.I_w_r * a_x / p.r_w_r

    columns = {"time": t, "delta": np.full_like(t, scenario.delta), "T_f": T_f, "T_r": T_r,
               "yaw_rate": yaw_rate, "omega_f": omega_f, "omega_r": omega_r, "a_x": a_x, "a_y": a_y,
               "F_s_fl": F_s_fl, "F_s_fr": F_s_fr, "F_s_rl": F_s_rl, "F_s_rr": F_s_rr,
               "a_z_f": a_z_f, "a_z_r": a_z_r, "a_phi_f": a_phi_f, "a_phi_r": a_phi_r}
    truth = dict(zip(FORCE_NAMES, (F_x_f, F_x_r, F_y_f, F_y_r_t, F_z_fl, F_z_fr, F_z_rl, F_z_rr)))
    columns.update({f"{name}_true": value for name, value in truth.items()})
    columns.update({"yaw_acceleration_true": yaw_acc, "omega_f_dot_true": a_x / p.r_w_f,
                    "omega_r_dot_true": a_x / p.r_w_r, "speed": speed})
    return columns
