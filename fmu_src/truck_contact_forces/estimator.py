"""The contact-force estimator: observers (docs/method.md section 4), spring forces between frames (5.6)
+ reconstruction (sections 5, 3.2) + the lateral forces following their load (5.8), no FMI.

The estimator is a pure function of one state, `EstimatorState` (the tuple of its filters' states,
laid out as one float64 vector by `truck_contract.state_vector`): `estimator_step(x, t, u, vehicle,
settings)` takes the state after the previous sample and one sample of the 16 inputs of section 6.1
(order of `signals.INPUTS`) measured at time t [s], and returns the state after it, whose `forces`
are the eight forces of section 1 at that time. The native FMU's C is generated from these
functions (`fmu_build/equations.py`); the sliding-mode observers' sub-step loop, whose count is a
parameter, is the one loop left to the caller: `estimator_step` is
`estimator_prepare`, `estimator_substeps` times `estimator_substep`, then `estimator_finish`.

Sample semantics, which the FMUs rely on for direct feedthrough (`ContactForceEstimator`):

- a sample at a later time than the previous one advances the observers by the elapsed time;
- a sample at the same time as the previous one (within round-off, `same_sample_time`) replaces
  it: the state before the previous sample is stepped again, so a host may set inputs and read
  outputs several times at one communication point;
- a sample with a NaN or infinite input, or one beyond its plausibility limit
  (`signals.Signal.limit`), is skipped: the filters keep their state and the forces are held;
  the next good sample is processed over the whole elapsed time.

Every bad-input condition sets a bit of `status` (see `signals.Status`).
"""

from __future__ import annotations

from typing import Annotated, NamedTuple

import numpy as np

from truck_contract.algebra import branch, flag, fmax, logical_and, logical_or, select
from truck_contract.codes import LateralMode, Observer
from truck_contract.constants import GRAVITY
from truck_contract.signals import (ADAPTED_NAMES, DERIVATIVE_NAMES, FORCE_NAMES, FRICTION_LIMIT, INPUT_LIMITS, INPUT_NAMES,
                                    LOAD_FACTOR, Status)
from truck_contract.state_vector import flatten, unflatten
from truck_contract.vehicle import VehicleParameters
from truck_contract.vehicle_model import front_axle_lateral_force, twin_scrub_moment, wheel_difference_moment

from .lateral_filter import LateralFilterState, lateral_filter_predict, lateral_filter_step
from .observers import (SlidingModeState, sliding_mode_finish, sliding_mode_substep, sliding_mode_substeps)
from .payload import (PayloadState, payload_axle_loads, payload_lever, payload_pitch_inertia, payload_start,
                      payload_update)
from .reconstruction import (axle_loads, axle_roll_lateral_force, axle_vertical_forces, lateral_forces_lateral_mode,
                             lateral_forces_paper_mode, longitudinal_forces)
from .settings import ObserverSettings
from .springs import (SpringConstants, SpringTrackerState, roll_stiffness_ratios_at, spring_constants,
                      spring_tracker_step)
from .wheel_model import WheelAxle, WheelFilterState, wheel_axle_constants, wheel_filter_load, wheel_filter_step
from .yaw_model import YawFilterState, yaw_filter_step

ZEROS3 = (0.0, 0.0, 0.0)


class EstimatorState(NamedTuple):
    """Everything the estimator keeps between samples; `estimator_start` gives it before the first."""

    observer: SlidingModeState = SlidingModeState()   # sections 4.1-4.3 (observers 1-3; 4 on the wheels without 4.7)
    yaw: YawFilterState = YawFilterState()            # observer 4's yaw-rate filter (4.5, 4.6)
    wheels: tuple = (WheelFilterState(), WheelFilterState())  # observer 4's wheel filters, front, rear (4.7)
    payload: PayloadState = PayloadState()            # section 5.5
    springs: SpringTrackerState = SpringTrackerState()  # sections 5.6, 5.7
    lateral: tuple = (LateralFilterState(), LateralFilterState())  # section 5.8, front, rear
    derivative: Annotated[tuple, "rad/s2"] = ZEROS3   # d/dt (yaw_rate, omega_f, omega_r) at the last sample
    sliding: Annotated[tuple, "-"] = ZEROS3           # 1.0: that channel's observer on its surface / converged
    observed: Annotated[float, "-"] = 0.0             # 1.0 once a sample was fed to the observers
    t_observed: Annotated[float, "s"] = 0.0           # time of the last sample fed to the observers
    forces: Annotated[tuple, "N"] = (0.0,) * len(FORCE_NAMES)  # order of signals.FORCES
    status: Annotated[float, "-"] = 0.0               # signals.Status bits of the last sample
    bad_inputs: Annotated[float, "-"] = 0.0           # bit i: input i was bad in the last sample


class Sample(NamedTuple):
    """What one sample carries from `estimator_prepare` through the observers' sub-steps to `estimator_finish`."""

    u: Annotated[tuple, "SI"] = (0.0,) * len(INPUT_NAMES)  # order of signals.INPUTS, the spring forces as tracked (5.6)
    good: Annotated[float, "-"] = 0.0          # 1.0: every input finite and within its limit
    h: Annotated[float, "s"] = 0.0             # since the last sample fed to the observers (0 at the first)
    measured: Annotated[tuple, "rad/s"] = ZEROS3  # yaw_rate, omega_f, omega_r
    known: Annotated[tuple, "rad/s2"] = ZEROS3    # the known part of their derivatives (section 4.1)
    dampers: Annotated[tuple, "N"] = (0.0,) * 4   # sum front, sum rear, difference front, difference rear (5.6)
    roll_acceleration: Annotated[float, "rad/s2"] = 0.0  # the body's (5.6)
    F_z: Annotated[tuple, "N"] = (0.0, 0.0)       # this sample's axle loads (5.1)
    loads: Annotated[tuple, "N"] = (0.0, 0.0)     # the static axle loads as weighed before this sample (5.5)
    kalman: Annotated[tuple, "rad/s2"] = ZEROS3   # observer 4: its yaw and wheel derivative estimates (4.5-4.7)


class EstimatorConstants(NamedTuple):
    """What the estimator computes once from the parameters (`estimator_constants`)."""

    springs: SpringConstants = SpringConstants()
    wheels: tuple = (WheelAxle(), WheelAxle())  # front, rear (section 4.7)
    limits: Annotated[tuple, "N"] = (0.0,) * 4  # plausible in-plane forces front, rear, wheel loads front, rear (5.4)


def plausibility_limits(vehicle: VehicleParameters) -> tuple:
    """Section 5.4: the largest in-plane force of the front and the rear axle and the largest load of a front
    and a rear wheel [N] the vehicle can carry, from the static axle loads."""
    p = vehicle
    weight = p.m * GRAVITY
    front, rear = weight * p.front_axle_share, weight * (1.0 - p.front_axle_share)  # static axle loads [N]
    return (FRICTION_LIMIT * LOAD_FACTOR * front, FRICTION_LIMIT * LOAD_FACTOR * rear, LOAD_FACTOR * front / 2.0,
            LOAD_FACTOR * rear / 2.0)


def estimator_constants(vehicle: VehicleParameters, settings: ObserverSettings) -> EstimatorConstants:
    return EstimatorConstants(spring_constants(vehicle, settings.springs),
                              (wheel_axle_constants(vehicle, 0), wheel_axle_constants(vehicle, 1)),
                              plausibility_limits(vehicle))


def estimator_start(vehicle: VehicleParameters, settings: ObserverSettings) -> EstimatorState:
    """The state before the first sample."""
    return EstimatorState(payload=payload_start(vehicle))


def same_sample_time(t: float, t_last: float) -> bool:
    """True if `t` [s] is the time `t_last` [s] of the last sample up to the round-off of accumulated time:
    masters compute communication points as t0 + k h or as a running sum, which must not make one instant
    look like two."""
    return abs(t - t_last) <= 1e-9 + 1e-12 * abs(t)


_INPUT_BITS = tuple(float(1 << i) for i in range(len(INPUT_NAMES)))  # bit i of input i, as a float


def bad_input_bits(u) -> float:
    """Bit i set for each input i that is NaN, infinite or beyond its limit (`signals.INPUT_LIMITS`)."""
    bits = 0.0
    for value, limit, bit in zip(u, INPUT_LIMITS, _INPUT_BITS):
        bits = bits + select(abs(value) <= limit, 0.0, bit)  # NaN fails the comparison
    return bits


def estimator_prepare(x: EstimatorState, t: float, u, c: EstimatorConstants, vehicle: VehicleParameters,
                      settings: ObserverSettings) -> tuple[EstimatorState, Sample]:
    """The sample `u` at `t` [s] up to the observers' sub-steps: the input checks, the spring tracking (5.6),
    the axle loads (5.1) and observer 4's Kalman filters (4.5-4.7)."""
    p, s = vehicle, settings
    good = bad_input_bits(u) == 0.0
    h = select(x.observed != 0.0, t - x.t_observed, 0.0)

    def prepared():
        delta, T_f, T_r, yaw_rate, omega_f, omega_r, a_x, a_y, F_s_fl, F_s_fr, F_s_rl, F_s_rr, \
            a_z_f, a_z_r, a_phi_f, a_phi_r = u
        uses_known_input = logical_or(s.observer == Observer.FIRST_ORDER, s.observer == Observer.SUPER_TWISTING_KNOWN_INPUT)
        known = select(uses_known_input, (0.0, T_f / p.I_w_f, T_r / p.I_w_r), ZEROS3)
        loads = payload_axle_loads(x.payload, p)  # N, as weighed before this sample (5.5)
        lever = payload_lever(x.payload, p)
        springs, tracked, dampers, roll_acceleration, pitch_acceleration = branch(
            s.springs.spring_tracking != 0.0,
            lambda: spring_tracker_step(x.springs, c.springs, h, (F_s_fl, F_s_fr, F_s_rl, F_s_rr), a_y,
                                        (a_z_f, a_z_r, a_phi_f, a_phi_r), loads,
                                        (x.payload.spring_front, x.payload.spring_rear),
                                        payload_pitch_inertia(x.payload, p), lever, p, s.springs, s.kalman),
            lambda: (x.springs, (F_s_fl, F_s_fr, F_s_rl, F_s_rr), (0.0, 0.0, 0.0, 0.0), 0.0, 0.0))
        F_s_fl, F_s_fr, F_s_rl, F_s_rr = tracked
        F_z = axle_loads(p, F_s_fl, F_s_fr, F_s_rl, F_s_rr, a_z_f, a_z_r, dampers[0], dampers[1])  # N (5.1)

        def kalman():
            speed = 0.5 * (omega_f * p.r_w_f + omega_r * p.r_w_r)  # m/s
            wheel_loads = (wheel_filter_load(F_z[0], loads[0]), wheel_filter_load(F_z[1], loads[1]))  # 4.8
            # the wheels' ground acceleration: the accelerometer above the pitch axis reads the body's pitch too (5.7)
            a_x_ground = a_x - lever * pitch_acceleration  # m/s2
            yaw, yaw_acceleration = yaw_filter_step(x.yaw, h, yaw_rate, delta, a_y, speed, p, s.yaw, s.kalman)

            def wheel_filters():
                front, omega_f_dot = wheel_filter_step(x.wheels[0], h, omega_f, T_f, a_x_ground, wheel_loads[0],
                                                       speed, c.wheels[0], s.wheels, s.kalman)
                rear, omega_r_dot = wheel_filter_step(x.wheels[1], h, omega_r, T_r, a_x_ground, wheel_loads[1],
                                                      speed, c.wheels[1], s.wheels, s.kalman)
                return (front, rear), (omega_f_dot, omega_r_dot)
            wheels, wheel_derivatives = branch(s.wheels.wheel_model != 0.0, wheel_filters,
                                               lambda: (x.wheels, (0.0, 0.0)))
            return yaw, wheels, (yaw_acceleration,) + wheel_derivatives
        yaw, wheels, kalman_derivatives = branch(s.observer == Observer.KALMAN_YAW, kalman,
                                                 lambda: (x.yaw, x.wheels, ZEROS3))
        sample = Sample((delta, T_f, T_r, yaw_rate, omega_f, omega_r, a_x, a_y, F_s_fl, F_s_fr, F_s_rl, F_s_rr,
                         a_z_f, a_z_r, a_phi_f, a_phi_r), 1.0, h, (yaw_rate, omega_f, omega_r), known, dampers,
                        roll_acceleration, F_z, loads, kalman_derivatives)
        return x._replace(springs=springs, yaw=yaw, wheels=wheels), sample

    def skipped():
        return x, Sample(u=tuple(u), h=h)
    return branch(good, prepared, skipped)


def runs_sliding_mode(settings: ObserverSettings):
    """The sliding-mode observer runs: observers 1-3, and observer 4 on the wheels without their filters (4.7)."""
    return logical_or(settings.observer != Observer.KALMAN_YAW, settings.wheels.wheel_model == 0.0)


def estimator_substeps(x: EstimatorState, sample: Sample, settings: ObserverSettings) -> float:
    """How many sub-steps of the sliding-mode observer this sample takes (section 4.3)."""
    return select(logical_and(sample.good != 0.0, runs_sliding_mode(settings)),
                  sliding_mode_substeps(x.observer, sample.h, settings), 0.0)


def estimator_substep(x: EstimatorState, sample: Sample, j: float, settings: ObserverSettings) -> EstimatorState:
    """Sub-step j of `estimator_substeps` of the sliding-mode observer (section 4.3)."""
    return x._replace(observer=sliding_mode_substep(x.observer, j, sample.h, sample.measured, sample.known,
                                                    settings))


def estimator_finish(entry: EstimatorState, x: EstimatorState, sample: Sample, t: float, c: EstimatorConstants,
                     vehicle: VehicleParameters, settings: ObserverSettings) -> EstimatorState:
    """The sample after the observers' sub-steps: their estimates, the payload adaptation (5.5), the
    reconstruction (5, 3.2, 5.8), the plausibility checks (5.4); `entry` is the state before the sample,
    kept when the sample is skipped."""
    p, s = vehicle, settings

    def finished():
        h = sample.h
        slides = runs_sliding_mode(s)
        observer = branch(slides, lambda: sliding_mode_finish(x.observer, h, sample.measured, sample.known, s),
                          lambda: x.observer)
        converged = flag(entry.yaw.initialised != 0.0)  # observer 4: its filters stepped before this sample
        derivative, sliding = branch(
            s.observer == Observer.KALMAN_YAW,
            lambda: select(s.wheels.wheel_model != 0.0,
                           (sample.kalman, (converged, converged, converged)),
                           ((sample.kalman[0],) + observer.derivative[1:], (converged,) + observer.sliding[1:])),
            lambda: (observer.derivative, observer.sliding))
        u = sample.u
        payload = branch(s.payload.payload_adaptation != 0.0,
                         lambda: payload_update(x.payload, h, u[6], u[8] + u[9], u[10] + u[11], p, s.payload),
                         lambda: x.payload)
        forces, status, lateral = reconstruct(x, sample, derivative, payload, p, s, c.springs.static_spring_loads)
        finite = logical_and(_all_finite(forces), _all_finite(derivative))
        status = status + select(logical_and(sliding[0] != 0.0, logical_and(sliding[1] != 0.0, sliding[2] != 0.0)),
                                 0.0, float(Status.OBSERVER_NOT_SLIDING))
        status = status + select(plausible(forces, c.limits), 0.0, float(Status.FORCE_IMPLAUSIBLE))
        stepped = x._replace(observer=observer, payload=payload, lateral=lateral, derivative=derivative,
                             sliding=sliding, observed=1.0, t_observed=t, forces=forces, status=status,
                             bad_inputs=0.0)
        # a last guard: never output a non-finite force, whatever the cause
        return select(finite, stepped, entry._replace(status=float(Status.INPUT_NOT_FINITE),
                                                      bad_inputs=float((1 << len(INPUT_NAMES)) - 1)))

    return branch(sample.good != 0.0, finished,
                  lambda: entry._replace(status=float(Status.INPUT_NOT_FINITE), bad_inputs=bad_input_bits(sample.u)))


def _all_finite(values):
    """True if every value is finite (v - v is 0 for a finite v, NaN for an infinite or NaN one)."""
    total = 0.0
    for v in values:
        total = total + (v - v)
    return total == 0.0


def plausible(forces, limits):
    """Section 5.4: every force within what the vehicle can carry (`plausibility_limits`)."""
    front_limit, rear_limit, wheel_f, wheel_r = limits
    F_x_f, F_x_r, F_y_f, F_y_r, F_z_fl, F_z_fr, F_z_rl, F_z_rr = forces
    within = (abs(F_x_f) <= front_limit, abs(F_y_f) <= front_limit, abs(F_x_r) <= rear_limit,
              abs(F_y_r) <= rear_limit, abs(F_z_fl) <= wheel_f, abs(F_z_fr) <= wheel_f, abs(F_z_rl) <= wheel_r,
              abs(F_z_rr) <= wheel_r)
    result = within[0]
    for condition in within[1:]:
        result = logical_and(result, condition)
    return result


def rolling_load(load, omega):
    """The axle load [N] with the sign of the wheel speed omega [rad/s] (rolling backwards: against the
    rolling resistance's direction, section 5.1); a zero speed counts as forwards, whatever its sign bit."""
    return select(omega < 0.0, -load, load)


def reconstruct(x: EstimatorState, sample: Sample, derivative, body: PayloadState, vehicle: VehicleParameters,
                settings: ObserverSettings, static_spring_loads):
    """Sections 5 and 3.2 for one sample, with the bad-input rules of section 5.4: (forces, status bits, the
    lateral force filters' states). `body` gives m, l_f, l_r, I_z and the spring loads as weighed (5.5),
    `static_spring_loads` (front, rear) [N] the parameters' (`SpringConstants.static_spring_loads`)."""
    p, s = vehicle, settings
    delta, T_f, T_r, yaw_rate, omega_f, omega_r, a_x, a_y, F_s_fl, F_s_fr, F_s_rl, F_s_rr, \
        a_z_f, a_z_r, a_phi_f, a_phi_r = sample.u
    yaw_acc, omega_f_dot, omega_r_dot = derivative
    damper_sum_f, damper_sum_r, damper_f, damper_r = sample.dampers
    F_z_front, F_z_rear = sample.F_z
    h, loads = sample.h, sample.loads
    standstill = fmax(abs(omega_f) * p.r_w_f, abs(omega_r) * p.r_w_r) < s.limits.v_standstill

    def held_brake():
        # A held brake makes T a capacity, not the torque the tyre reacts: the wheel
        # equation does not apply. Take the body equation, split by static axle load.
        front_share = body.l_r / (body.l_f + body.l_r)
        return body.m * a_x * front_share, body.m * a_x * (1.0 - front_share)
    F_x_f, F_x_r = branch(standstill, held_brake,
                          lambda: longitudinal_forces(p, T_f, T_r, omega_f_dot, omega_r_dot,
                                                      rolling_load(F_z_front, omega_f), rolling_load(F_z_rear, omega_r)))
    status = select(standstill, float(Status.STANDSTILL), 0.0)

    def out_of_range():
        lateral = tuple(lateral_filter_predict(k, h, s.lateral.q_lateral_filter) for k in x.lateral)
        return (F_x_f, F_x_r) + x.forces[2:], status + float(Status.STEERING_OUT_OF_RANGE), lateral

    # the rear twin tyres' scrub takes its share of the yaw moment (section 5.2)
    speed = fmax(0.5 * (abs(omega_f) * p.r_w_f + abs(omega_r) * p.r_w_r), s.limits.v_standstill)  # m/s
    twins = branch(speed > 0.0, lambda: twin_scrub_moment(p.tyre_slip_stiffness_r, F_z_rear, p.twin_spacing_r,
                                                          yaw_rate, speed), lambda: 0.0)  # N.m
    # and so do the left and right wheels' unequal forces, at the last sample's forces (section 5.2)
    _, _, F_y_f_last, _, F_z_fl_last, F_z_fr_last, F_z_rl_last, F_z_rr_last = x.forces
    wheels = branch(s.wheel_moments != 0.0,
                    lambda: wheel_difference_moment(p.f_rr, p.l_t_f, p.l_t_r, delta, F_y_f_last, F_z_fl_last,
                                                    F_z_fr_last, F_z_rl_last, F_z_rr_last),
                    lambda: 0.0)  # N.m
    yaw_moment = twins + wheels  # N.m, the tyres' besides that of the axles' lateral forces

    def in_range():
        def paper_mode():
            straight = abs(delta) < s.limits.delta_min
            F_y = branch(straight, lambda: (0.0, 0.0),
                         lambda: lateral_forces_paper_mode(body, delta, F_x_f, F_x_r, a_x, yaw_acc, yaw_moment))
            return F_y, select(straight, float(Status.STRAIGHT_LINE_PAPER_MODE), 0.0), x.lateral

        def lateral_mode():
            # the axles do not share the body's roll acceleration the accelerometer reads (section 5.2)
            roll_force = ((p.m_a_f + p.m_a_r) * payload_lever(body, p)) * sample.roll_acceleration  # N
            # nor their own roll about their roll centres, which the axle accelerometers read (section 5.2)
            axle_roll_forces = (axle_roll_lateral_force(p.m_a_f, p.h_rc_f, p.h_a_f, a_phi_f),
                                axle_roll_lateral_force(p.m_a_r, p.h_rc_r, p.h_a_r, a_phi_r))  # N
            F_y = lateral_forces_lateral_mode(body, delta, F_x_f, a_y, yaw_acc, roll_force, axle_roll_forces,
                                              yaw_moment)

            def filtered():
                # each axle's force as its load times a smooth force-to-load ratio (section 5.8)
                noise = body.m * s.lateral.noise_a_y  # N, of m a_y
                front, F_y_f = lateral_filter_step(x.lateral[0], h, F_y[0], wheel_filter_load(F_z_front, loads[0]),
                                                   noise, s.lateral.q_lateral_filter)
                rear, F_y_r = lateral_filter_step(x.lateral[1], h, F_y[1], wheel_filter_load(F_z_rear, loads[1]),
                                                  noise, s.lateral.q_lateral_filter)
                return (F_y_f, F_y_r), (front, rear)
            F_y, lateral = branch(s.lateral.lateral_filter != 0.0, filtered, lambda: (F_y, x.lateral))
            return F_y, 0.0, lateral
        (F_y_f, F_y_r), mode_status, lateral = branch(s.lateral_mode == LateralMode.PAPER, paper_mode, lateral_mode)
        # the anti-roll bars' share at the weighed spring loads (section 5.5)
        q_f, q_r = roll_stiffness_ratios_at(p, (body.spring_front, body.spring_rear), static_spring_loads)
        F_z_fl, F_z_fr = axle_vertical_forces(p.m_a_f, p.I_a_f, p.l_t_f, p.l_s_f, p.h_rc_f, F_s_fl, F_s_fr,
                                              a_z_f, a_phi_f, front_axle_lateral_force(delta, F_x_f, F_y_f),
                                              q_f, a_y, p.h_a_f, damper_f, damper_sum_f)
        F_z_rl, F_z_rr = axle_vertical_forces(p.m_a_r, p.I_a_r, p.l_t_r, p.l_s_r, p.h_rc_r, F_s_rl, F_s_rr,
                                              a_z_r, a_phi_r, F_y_r, q_r, a_y, p.h_a_r, damper_r, damper_sum_r)
        return (F_x_f, F_x_r, F_y_f, F_y_r, F_z_fl, F_z_fr, F_z_rl, F_z_rr), status + mode_status, lateral

    return branch(abs(delta) >= s.limits.delta_max, out_of_range, in_range)


def estimator_step(x: EstimatorState, t: float, u, c: EstimatorConstants, vehicle: VehicleParameters,
                   settings: ObserverSettings) -> EstimatorState:
    """One sample: `estimator_prepare`, the sliding-mode observer's sub-steps, `estimator_finish`; `c` is
    `estimator_constants(vehicle, settings)`."""
    state, sample = estimator_prepare(x, t, u, c, vehicle, settings)
    for j in range(int(estimator_substeps(state, sample, settings))):
        state = estimator_substep(state, sample, float(j), settings)
    return estimator_finish(x, state, sample, t, c, vehicle, settings)


class ContactForceEstimator:
    """Estimator of the eight contact forces from the signals of section 6.1: the state of `estimator_step`
    with the sample semantics of the module's docstring."""

    def __init__(self, vehicle: VehicleParameters, settings: ObserverSettings | None = None) -> None:
        self.vehicle = vehicle
        self.settings = settings if settings is not None else ObserverSettings()
        self.constants = estimator_constants(self.vehicle, self.settings)
        self.start = estimator_start(self.vehicle, self.settings)
        self.reset()

    def reset(self) -> None:
        """Back to the state before the first sample."""
        self.state = self.start
        self.before_last_sample = None  # the state before the last sample, which a same-time sample replaces
        self.t_last = None              # time of the last sample [s]

    @property
    def forces(self) -> tuple[float, ...]:
        """The eight forces [N] at the last sample (order of signals.FORCES)."""
        return self.state.forces

    @property
    def status(self) -> int:
        return int(self.state.status)

    @property
    def bad_inputs(self) -> tuple[str, ...]:
        """Names of the bad inputs of the last sample."""
        bits = int(self.state.bad_inputs)
        return tuple(name for i, name in enumerate(INPUT_NAMES) if bits >> i & 1) if bits else ()

    @property
    def derivatives(self) -> tuple[float, float, float]:
        """Estimates of d/dt [yaw_rate, omega_f, omega_r] [rad/s2] at the last sample."""
        return self.state.derivative

    @property
    def adapted(self) -> tuple[float, float, float]:
        """m [kg], l_f [m], I_z [kg.m2] used at the last sample (the parameters' without adaptation)."""
        b = self.state.payload
        return (b.m, b.l_f, b.I_z)

    def get_state(self) -> list[float]:
        """The complete state as a flat list of floats (`state_vector`): whether a sample was taken, its time,
        the state after it, and the state before it (for FMU get/set state and rollback)."""
        taken = self.t_last is not None
        before = self.before_last_sample if taken else self.start
        return [float(taken), self.t_last if taken else 0.0] + flatten(self.state) + flatten(before)

    def set_state(self, values) -> None:
        """Restore a state of `get_state` (a sequence of floats as long as it)."""
        values = [float(v) for v in values]
        n = len(flatten(self.start))
        if len(values) != 2 + 2 * n:
            raise ValueError(f"an estimator state has {2 + 2 * n} values, not {len(values)}")
        taken = values[0] != 0.0
        self.t_last = values[1] if taken else None
        self.state = unflatten(self.start, values[2:2 + n])
        self.before_last_sample = unflatten(self.start, values[2 + n:]) if taken else None

    def has_sample_at(self, t: float) -> bool:
        """True if the last sample was taken at `t` [s] (`same_sample_time`)."""
        return self.t_last is not None and same_sample_time(t, self.t_last)

    def update(self, t: float, inputs) -> tuple[float, ...]:
        """Process the sample `inputs` (16 values, order of signals.INPUTS) taken at `t` [s].

        Returns the eight forces [N] as a tuple (order of signals.FORCES); `status`, `bad_inputs` and
        `derivatives` describe the sample. Raises ValueError if t is before the last sample.
        """
        if self.has_sample_at(t):
            t = self.t_last
            self.state = self.before_last_sample
        elif self.t_last is not None and t < self.t_last:
            raise ValueError(f"sample time {t} s is before the previous sample at {self.t_last} s")
        self.before_last_sample = self.state
        self.t_last = t
        self.state = estimator_step(self.state, t, tuple(map(float, inputs)), self.constants, self.vehicle,
                                    self.settings)
        return self.state.forces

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
