"""The contact-force estimator: observers (docs/method.md section 4), spring forces between frames (5.6)
+ reconstruction (sections 5, 3.2) + the lateral forces following their load (5.8), no FMI.

`ContactForceEstimator.update(t, inputs)` takes one sample of the 16 inputs of section 6.1 (in
the order of `signals.INPUTS`) measured at time t [s] and returns the eight forces of section 1
at that time. Sample semantics, which the FMU relies on for direct feedthrough:

- a sample at a later time than the previous one advances the observers by the elapsed time;
- a sample at the same time as the previous one (within round-off, `has_sample_at`)
  replaces it (the observers are rolled back to before the previous sample and advanced
  again), so a host may set inputs and read outputs several times at one communication point;
- a sample with a NaN or infinite input, or one beyond its plausibility limit
  (`signals.Signal.limit`), is skipped: the observers keep their state and the forces are
  held; the next good sample is processed over the whole elapsed time.

Every bad-input condition sets a bit of `status` (see `signals.Status`).
"""

from __future__ import annotations

import math

import numpy as np

from truck_contract.codes import Discretisation, LateralMode, Observer
from truck_contract.constants import GRAVITY
from truck_contract.signals import (ADAPTED_NAMES, DERIVATIVE_NAMES, FORCE_NAMES, FRICTION_LIMIT, INPUT_LIMITS, INPUT_NAMES,
                                    LOAD_FACTOR, Status)
from truck_contract.vehicle import VehicleParameters
from truck_contract.vehicle_model import front_axle_lateral_force

from .lateral_filter import LateralForceFilter
from .observers import FirstOrderSlidingModeObserver, SuperTwistingDifferentiator
from .payload import PayloadAdaptation
from .reconstruction import (axle_loads, axle_vertical_forces, lateral_forces_lateral_mode,
                             lateral_forces_paper_mode, longitudinal_forces)
from .settings import ObserverSettings
from .springs import SpringForceTracker
from .wheel_model import WheelTyreFilter, wheel_filter_load
from .yaw_model import RELAXATION_RADII, KalmanYawObserver, SingleTrackYawFilter


def _within_limits(u) -> bool:
    """True if every |u[i]| <= INPUT_LIMITS[i]; NaN fails the comparison, so it is False for NaN too."""
    for value, limit in zip(u, INPUT_LIMITS):
        if not abs(value) <= limit:
            return False
    return True


def make_observer(settings: ObserverSettings, vehicle: VehicleParameters):
    """The observer of `settings.observer` for the channels [yaw_rate, omega_f, omega_r]."""
    options = dict(implicit=settings.discretisation == Discretisation.IMPLICIT, n_substeps=settings.n_substeps,
                   lead_compensation=settings.lead_compensation)
    if settings.observer == Observer.FIRST_ORDER:
        return FirstOrderSlidingModeObserver(settings.K, settings.tau_eq, **options)
    super_twisting = SuperTwistingDifferentiator(
        settings.alpha, settings.lambda_, use_known_input=settings.observer == Observer.SUPER_TWISTING_KNOWN_INPUT,
        **options)
    if settings.observer == Observer.KALMAN_YAW:
        s, p = settings, vehicle
        wheels = None
        if s.wheel_model:
            wheels = (WheelTyreFilter(p.I_w_f, p.r_w_f, p.tyre_slip_stiffness_f, p.tyre_relaxation_length_f,
                                      s.q_wheel_model, s.q_wheel_model_bias, s.noise_T, s.noise_omega,
                                      s.hold_max),
                      WheelTyreFilter(p.I_w_r, p.r_w_r, p.tyre_slip_stiffness_r, p.tyre_relaxation_length_r,
                                      s.q_wheel_model, s.q_wheel_model_bias, s.noise_T, s.noise_omega,
                                      s.hold_max))
        return KalmanYawObserver(super_twisting, SingleTrackYawFilter(
            s.q_r, s.noise_r, s.hold_max, s.yaw_model, s.noise_yaw_model, s.q_yaw_model_slip, s.q_yaw_model_a_y,
            s.q_yaw_model_bias,
            wheelbase=p.l_f + p.l_r, relaxation_length=RELAXATION_RADII * 0.5 * (p.r_w_f + p.r_w_r)), wheels)
    return super_twisting


class ContactForceEstimator:
    """Estimator of the eight contact forces from the signals of section 6.1."""

    def __init__(self, vehicle: VehicleParameters, settings: ObserverSettings | None = None) -> None:
        self.vehicle = vehicle
        self.settings = settings if settings is not None else ObserverSettings()
        self.observer = make_observer(self.settings, vehicle)
        self.payload = PayloadAdaptation(vehicle, self.settings.payload_time_constant, self.settings.payload_a_x_max)
        self._adapts_payload = self.settings.payload_adaptation
        s = self.settings
        self.springs = SpringForceTracker(vehicle, s.noise_F_s, s.q_F_s_sum, s.q_F_s_gain, s.q_F_s_level,
                                          s.q_F_s_rate, s.hold_max)
        self._tracks_springs = s.spring_tracking
        self.lateral = [LateralForceFilter(s.q_lateral_filter) for _ in range(2)]  # front, rear (5.8)
        self._filters_lateral = s.lateral_filter and s.lateral_mode == LateralMode.LATERAL
        p = vehicle
        self._uses_known_input = self.settings.observer in (Observer.FIRST_ORDER,
                                                            Observer.SUPER_TWISTING_KNOWN_INPUT)
        self._passes_single_track = self.settings.observer == Observer.KALMAN_YAW
        self._paper_lateral_mode = self.settings.lateral_mode == LateralMode.PAPER
        # plausibility limits of section 5.4 [N]: per axle in-plane, per wheel vertical
        weight = p.m * GRAVITY
        front, rear = weight * p.front_axle_share, weight * (1.0 - p.front_axle_share)  # static axle loads
        self._in_plane_limit = (FRICTION_LIMIT * LOAD_FACTOR * front, FRICTION_LIMIT * LOAD_FACTOR * rear)
        self._wheel_limit = (LOAD_FACTOR * front / 2.0, LOAD_FACTOR * rear / 2.0)
        self.reset()

    def reset(self) -> None:
        """Back to the state before the first sample."""
        self.observer.reset()
        self.payload.reset()
        self.springs.reset()
        for f in self.lateral:
            f.reset()
        self.t_last = None                    # time of the last sample [s]
        self.t_observed = None                # time of the last sample fed to the observers [s]
        self.forces = (0.0,) * len(FORCE_NAMES)  # [N], order of signals.FORCES
        self.status = 0
        self.bad_inputs: tuple[str, ...] = ()  # names of the non-finite inputs of the last sample
        self._before_last_sample = None

    @property
    def derivatives(self) -> tuple[float, float, float]:
        """Estimates of d/dt [yaw_rate, omega_f, omega_r] [rad/s2] at the last sample."""
        return self.observer.derivative

    @property
    def adapted(self) -> tuple[float, float, float]:
        """m [kg], l_f [m], I_z [kg.m2] used at the last sample (the parameters' without adaptation)."""
        return (self.payload.m, self.payload.l_f, self.payload.I_z)

    def _snapshot(self) -> tuple:
        return (self.observer.get_state(), self.payload.get_state(), self.springs.get_state(),
                tuple(f.get_state() for f in self.lateral), self.t_last, self.t_observed, self.forces, self.status,
                self.bad_inputs)

    def _restore(self, snapshot: tuple) -> None:
        (observer_state, payload_state, springs_state, lateral_state, self.t_last, self.t_observed, self.forces,
         self.status, self.bad_inputs) = snapshot
        self.observer.set_state(observer_state)
        self.payload.set_state(payload_state)
        self.springs.set_state(springs_state)
        for f, state in zip(self.lateral, lateral_state):
            f.set_state(state)

    def get_state(self) -> tuple:
        """Snapshot of the complete estimator state (for FMU get/set state and rollback)."""
        return self._snapshot(), self._before_last_sample

    def set_state(self, state: tuple) -> None:
        snapshot, self._before_last_sample = state
        self._restore(snapshot)

    def has_sample_at(self, t: float) -> bool:
        """True if the last sample was taken at `t` [s], up to round-off of accumulated time.

        Masters compute communication points as t0 + k h or as a running sum; the two differ
        by round-off, which must not make one instant look like two.
        """
        return self.t_last is not None and abs(t - self.t_last) <= 1e-9 + 1e-12 * abs(t)

    def update(self, t: float, inputs) -> tuple[float, ...]:
        """Process the sample `inputs` (16 values, order of signals.INPUTS) taken at `t` [s].

        Returns the eight forces [N] as a tuple (order of signals.FORCES); `status`, `bad_inputs` and
        `derivatives` describe the sample. Raises ValueError if t is before the last sample.
        """
        if self.has_sample_at(t):
            t = self.t_last
            self._restore(self._before_last_sample)
        elif self.t_last is not None and t < self.t_last:
            raise ValueError(f"sample time {t} s is before the previous sample at {self.t_last} s")
        self._before_last_sample = self._snapshot()
        self.t_last = t

        u = list(map(float, inputs))
        if not _within_limits(u):
            self.bad_inputs = tuple(name for name, value, limit in zip(INPUT_NAMES, u, INPUT_LIMITS)
                                    if not abs(value) <= limit)
            self.status = Status.INPUT_NOT_FINITE
            return self.forces
        self.bad_inputs = ()

        h = 0.0 if self.t_observed is None else t - self.t_observed
        delta, T_f, T_r, yaw_rate, omega_f, omega_r, a_x, a_y, F_s_fl, F_s_fr, F_s_rl, F_s_rr, \
            a_z_f, a_z_r, a_phi_f, a_phi_r = u
        f_known = (0.0, T_f / self.vehicle.I_w_f, T_r / self.vehicle.I_w_r) if self._uses_known_input else None
        loads = self.payload.axle_loads()  # N, as weighed before this sample (5.5)
        dampers, roll_acceleration, pitch_acceleration = (0.0, 0.0, 0.0, 0.0), 0.0, 0.0  # N; rad/s2 (5.6, 5.7)
        if self._tracks_springs:
            (F_s_fl, F_s_fr, F_s_rl, F_s_rr), dampers, roll_acceleration, pitch_acceleration = self.springs.step(
                h, (F_s_fl, F_s_fr, F_s_rl, F_s_rr), a_y, (a_z_f, a_z_r, a_phi_f, a_phi_r), loads,
                (self.payload.spring_front, self.payload.spring_rear), self.payload.pitch_inertia(),
                self.payload.roll_lever())
        F_z_front, F_z_rear = axle_loads(self.vehicle, F_s_fl, F_s_fr, F_s_rl, F_s_rr, a_z_f, a_z_r, dampers[0],
                                         dampers[1])  # N, this sample's (section 5.1)
        if self._passes_single_track:
            speed = 0.5 * (omega_f * self.vehicle.r_w_f + omega_r * self.vehicle.r_w_r)  # m/s
            wheel_loads = (wheel_filter_load(F_z_front, loads[0]), wheel_filter_load(F_z_rear, loads[1]))  # 4.8
            # the wheels' ground acceleration: the accelerometer above the pitch axis reads the body's pitch too (5.7)
            a_x_ground = a_x - self.payload.roll_lever() * pitch_acceleration  # m/s2
            yaw_acc, omega_f_dot, omega_r_dot = self.observer.step(h, (yaw_rate, omega_f, omega_r), f_known,
                                                                   (delta, a_y, speed),
                                                                   (T_f, T_r, a_x_ground) + wheel_loads)
        else:
            yaw_acc, omega_f_dot, omega_r_dot = self.observer.step(h, (yaw_rate, omega_f, omega_r), f_known)
        if self._adapts_payload:
            self.payload.update(h, a_x, F_s_fl + F_s_fr, F_s_rl + F_s_rr)

        forces, status = self._reconstruct(delta, T_f, T_r, omega_f, omega_r, a_x, a_y,
                                           F_s_fl, F_s_fr, F_s_rl, F_s_rr, a_z_f, a_z_r, a_phi_f, a_phi_r,
                                           yaw_acc, omega_f_dot, omega_r_dot, dampers, roll_acceleration,
                                           F_z_front, F_z_rear, h, loads)
        if not all(map(math.isfinite, forces + self.observer.derivative)):
            # a last guard: never output a non-finite force, whatever the cause
            self.observer.set_state(self._before_last_sample[0])
            self.payload.set_state(self._before_last_sample[1])
            self.springs.set_state(self._before_last_sample[2])
            for f, state in zip(self.lateral, self._before_last_sample[3]):
                f.set_state(state)
            self.bad_inputs = INPUT_NAMES
            self.status = Status.INPUT_NOT_FINITE
            return self.forces
        if not all(self.observer.sliding):
            status |= Status.OBSERVER_NOT_SLIDING
        if not self._plausible(forces):
            status |= Status.FORCE_IMPLAUSIBLE
        self.t_observed = t
        self.forces = forces
        self.status = status
        return forces

    def _plausible(self, forces: tuple[float, ...]) -> bool:
        """Section 5.4: every force within what the vehicle can carry."""
        F_x_f, F_x_r, F_y_f, F_y_r, F_z_fl, F_z_fr, F_z_rl, F_z_rr = forces
        front, rear = self._in_plane_limit
        wheel_f, wheel_r = self._wheel_limit
        return (abs(F_x_f) <= front and abs(F_y_f) <= front and abs(F_x_r) <= rear and abs(F_y_r) <= rear
                and abs(F_z_fl) <= wheel_f and abs(F_z_fr) <= wheel_f and abs(F_z_rl) <= wheel_r
                and abs(F_z_rr) <= wheel_r)

    def _reconstruct(self, delta, T_f, T_r, omega_f, omega_r, a_x, a_y, F_s_fl, F_s_fr, F_s_rl, F_s_rr,
                     a_z_f, a_z_r, a_phi_f, a_phi_r, yaw_acc, omega_f_dot, omega_r_dot, dampers, roll_acceleration,
                     F_z_front, F_z_rear, h, loads):
        """Sections 5 and 3.2 for one sample, with the bad-input rules of section 5.4; `dampers` (sum front,
        sum rear, difference front, difference rear) [N] and the body's `roll_acceleration` [rad/s2] are the
        spring tracking's (section 5.6), `F_z_front`, `F_z_rear` [N] the axle loads (`axle_loads`); h [s] the
        time since the previous sample and `loads` (front, rear) [N] the static axle loads as weighed (5.5), for
        the lateral force filters (5.8)."""
        p, s, body = self.vehicle, self.settings, self.payload  # body: m, l_f, l_r, I_z, roll_lever() (5.5)
        status = 0
        damper_sum_f, damper_sum_r, damper_f, damper_r = dampers
        if max(abs(omega_f) * p.r_w_f, abs(omega_r) * p.r_w_r) < s.v_standstill:
            # A held brake makes T a capacity, not the torque the tyre reacts: the wheel
            # equation does not apply. Take the body equation, split by static axle load.
            status |= Status.STANDSTILL
            front_share = body.l_r / (body.l_f + body.l_r)
            F_x_f, F_x_r = body.m * a_x * front_share, body.m * a_x * (1.0 - front_share)
        else:
            F_x_f, F_x_r = longitudinal_forces(p, T_f, T_r, omega_f_dot, omega_r_dot,
                                               math.copysign(F_z_front, omega_f), math.copysign(F_z_rear, omega_r))

        if abs(delta) >= s.delta_max:
            status |= Status.STEERING_OUT_OF_RANGE
            for f in self.lateral:
                f.predict(h)
            return (F_x_f, F_x_r) + self.forces[2:], status
        if self._paper_lateral_mode:
            if abs(delta) < s.delta_min:
                status |= Status.STRAIGHT_LINE_PAPER_MODE
                F_y_f = F_y_r = 0.0
            else:
                F_y_f, F_y_r = lateral_forces_paper_mode(body, delta, F_x_f, F_x_r, a_x, yaw_acc)
        else:
            # the axles do not share the body's roll acceleration the accelerometer reads (section 5.2)
            roll_force = ((p.m_a_f + p.m_a_r) * body.roll_lever()) * roll_acceleration  # N
            F_y_f, F_y_r = lateral_forces_lateral_mode(body, delta, F_x_f, a_y, yaw_acc, roll_force)
            if self._filters_lateral:
                # each axle's force as its load times a smooth force-to-load ratio (section 5.8)
                noise = body.m * s.noise_a_y  # N, of m a_y
                F_y_f = self.lateral[0].step(h, F_y_f, wheel_filter_load(F_z_front, loads[0]), noise)
                F_y_r = self.lateral[1].step(h, F_y_r, wheel_filter_load(F_z_rear, loads[1]), noise)

        F_z_fl, F_z_fr = axle_vertical_forces(p.m_a_f, p.I_a_f, p.l_t_f, p.l_s_f, p.h_rc_f, F_s_fl, F_s_fr,
                                              a_z_f, a_phi_f, front_axle_lateral_force(delta, F_x_f, F_y_f),
                                              p.roll_stiffness_ratio_f, a_y, p.h_a_f, damper_f, damper_sum_f)
        F_z_rl, F_z_rr = axle_vertical_forces(p.m_a_r, p.I_a_r, p.l_t_r, p.l_s_r, p.h_rc_r, F_s_rl, F_s_rr,
                                              a_z_r, a_phi_r, F_y_r, p.roll_stiffness_ratio_r, a_y, p.h_a_r, damper_r,
                                              damper_sum_r)
        return (F_x_f, F_x_r, F_y_f, F_y_r, F_z_fl, F_z_fr, F_z_rl, F_z_rr), status

    def run(self, times, inputs) -> dict[str, np.ndarray]:
        """Process a whole record: `times` [s] (n,), `inputs` (n, 16). Returns arrays by name.

        Keys: the force names [N], the derivative-estimate names [rad/s2], the adapted body
        parameters (`m_est` [kg], `l_f_est` [m], `I_z_est` [kg.m2]) and `estimator_status`.
        Resets the estimator first.
        """
        self.reset()
        times = np.asarray(times, dtype=float)
        inputs = np.asarray(inputs, dtype=float)
        forces = np.empty((times.size, len(FORCE_NAMES)))
        derivatives = np.empty((times.size, 3))
        adapted = np.empty((times.size, 3))
        status = np.empty(times.size, dtype=int)
        for k, (t, u) in enumerate(zip(times, inputs)):
            forces[k] = self.update(float(t), u)
            derivatives[k] = self.derivatives
            adapted[k] = self.adapted
            status[k] = self.status
        result = {name: forces[:, i] for i, name in enumerate(FORCE_NAMES)}
        result.update({name: derivatives[:, i] for i, name in enumerate(DERIVATIVE_NAMES)})
        result.update({name: adapted[:, i] for i, name in enumerate(ADAPTED_NAMES)})
        result["estimator_status"] = status
        return result
