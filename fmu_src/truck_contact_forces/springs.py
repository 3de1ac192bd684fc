"""Spring forces between their CAN frames, docs/method.md sections 5.6 and 5.7. No FMI.

The bellow pressures come every 100 ms (ASC4) with about 1 kPa of noise; the estimator runs
at the communication step (10 ms). A held frame is 100 ms old at its end, and the vertical
forces take each axle's spring-force difference times (1 + q), q the anti-roll bar's share of
the roll stiffness (7.7 on the road truck's front axle), so both its age and its noise reach
the wheel loads amplified. Per axle, the sum and the difference of the two spring forces are
tracked separately, each by a suspension mode filter (`suspension_mode_step`, section 5.7): the
springs' stiffness times the axle's heave or roll against the body, which the axle accelerometer
drives through the body's mode on its springs, plus what the body's own motion puts on them
(section 5.6):

- the sum S = F_s_l + F_s_r (`spring_sum_step`): K e + S_b, S_b with the constant-jerk model of
  section 4.5, whose prediction carries it forward between frames; intensity q_F_s_sum W^2, W the
  axle's load as the payload adaptation weighs it (section 5.5), noise sqrt(2) noise_F_s;
- the difference D = F_s_l - F_s_r (`spring_difference_step`): kappa e + G y + r, the roll moment
  the springs carry following the lateral acceleration (10 ms, little noise) through the body's
  roll mode (`body_roll_model_step`: y is a_y through a lightly damped second-order lag at the
  vehicle's `body_roll_frequency`), with a gain G and a remainder r that the filter learns from the
  frames; the two axles' roll modes coupled through the body (`ROLL_COUPLING`). Two of them per
  axle: one trusts the axle's measured roll between frames (`FORCE_ROLL_INPUT_ERROR`) and gives the
  spring forces and dampers, the other follows the frames more closely (`MODE_INPUT_ERROR`) and gives
  the body's roll acceleration (section 5.7).

Each filter measures only on a new frame (a value repeated within `hold_max` is a held frame),
and a frame further from its prediction than the axle's load (`OUTLIER_LOAD_SHARE` times) is an
outlier, only predicted over, unless the frame before was one too (two in a row are a real
change): one corrupted reading does not spoil the forces that follow.
The forces given back are (S + D) / 2 and (S - D) / 2, with the dampers' forces (tau_d times the
springs' rate, section 3.2) and the body's roll acceleration (section 5.2) the same states give.

Every filter is a pure function of its state, a `typing.NamedTuple` (`ModeFilterState`,
`BodyRollState`, the tracker's `SpringTrackerState`; the default is the state before the first
sample): plain floats in the Python FMU; the native FMU's C is generated from the same code
(`truck_contract.algebra`: a choice on a value is a `branch` or a `select`).
"""

from __future__ import annotations

import math
from typing import Annotated, NamedTuple

from truck_contract.algebra import branch, flag, fmax, logical_and, logical_or, sqrt
from truck_contract.constants import GRAVITY
from truck_contract.vehicle import VehicleParameters

from .kalman import ONE, Measurement, TransitionShape, kalman_innovation, kalman_predict, kalman_scalar_update
from .observers import is_held_frame, is_outlier
from .payload import static_spring_loads
from .settings import KalmanDifferentiator, SpringTracking
from .tuning import (FORCE_ROLL_INPUT_ERROR, FORCE_ROLL_LATERAL_ERROR, INERTIA_FLOOR, MEAN_SQUARE_TIME, MODE_INPUT_ERROR,
                     MODE_START_DEVIATION, OUTLIER_LOAD_SHARE, ROLL_COUPLING, ROLL_GAIN_SCALE)

SUM_REGRESSORS = (1.0, 0.0)  # -, (u0, u1) of the spring-force sum's measurement S = K e + S_b (5.6)


def body_roll_damping_ratio(vehicle: VehicleParameters, spring_loads, damper_time_constants,
                            frequency: float | None = None) -> float:
    """Damping ratio [-] of the sprung body's roll mode (section 5.6): zeta = pi f C / K with f the
    roll frequency [Hz] (`frequency`, by default the `body_roll_frequency`) and C / K [s] the roll damping
    over the roll stiffness,
    sum tau_d S l_s^2 / sum (1 + q) S l_s^2 over the axles: the spring loads S (front, rear) [N]
    stand for the spring rates (air springs levelled to their load), tau_d (front, rear) [s] are
    the damper time constants at those loads, q the roll stiffness ratios there (`roll_stiffness_ratios_at`);
    0 without dampers or loads."""
    weights = [fmax(load, 0.0) * l_s * l_s for load, l_s in zip(spring_loads, (vehicle.l_s_f, vehicle.l_s_r))]
    damping = damper_time_constants[0] * weights[0] + damper_time_constants[1] * weights[1]
    ratios = roll_stiffness_ratios_at(vehicle, spring_loads)
    stiffness = (1.0 + ratios[0]) * weights[0] + (1.0 + ratios[1]) * weights[1]
    frequency = vehicle.body_roll_frequency if frequency is None else frequency
    return branch(stiffness > 0.0, lambda: math.pi * frequency * damping / stiffness, lambda: 0.0)


def static_roll_damping_ratio(vehicle: VehicleParameters) -> float:
    """The body's roll damping ratio [-] at the parameters' static spring loads, where the damper
    time constants are the parameters' (what the FMUs' start-up log states)."""
    return body_roll_damping_ratio(vehicle, static_spring_loads(vehicle),
                                   (vehicle.damper_time_constant_f, vehicle.damper_time_constant_r))


class BodyRollState(NamedTuple):
    """The body's roll mode driven by the lateral acceleration (`body_roll_model_step`); the default is the
    state before the first sample."""

    initialised: Annotated[float, "-"] = 0.0  # 1.0 once the first sample was taken
    y: Annotated[float, "m/s2"] = 0.0         # the roll mode's response to a_y
    rate: Annotated[float, "m/s3"] = 0.0      # dy/dt
    a_y_last: Annotated[float, "m/s2"] = 0.0  # the previous sample's a_y


def body_roll_model_step(state: BodyRollState, h: float, a_y: float, omega: float,
                         damping_ratio: float) -> tuple[BodyRollState, float, float]:
    """The body's roll mode driven by the lateral acceleration (section 5.6): y [m/s2] with
    d2y/dt2 = w^2 (a_y - y) - 2 zeta w dy/dt, w = 2 pi f, static gain 1, so that the spring-force
    difference is D = G y + r. Trapezoidal rule (Tustin) with a_y linear over the step, in closed
    form: stable for any step. w = 0 (f = 0): no roll mode, y = a_y and dy/dt = 0 (the regression on a_y),
    the state untouched. Start: y = a_y, dy/dt = 0.

    a_y [m/s2] sampled h [s] after the previous sample, with the mode's w [rad/s] and the damping ratio zeta [-]
    over the step; returns the next state, y [m/s2] and dy/dt [m/s3]."""
    def advanced():
        # (I - h A / 2) x_new = (I + h A / 2) x + h B (a_y_last + a_y) / 2, A = [[0, 1], [-w^2, -2 zeta w]]
        w2, half = omega * omega, 0.5 * h
        damping = h * damping_ratio * omega  # h zeta w
        r0 = state.y + half * state.rate
        r1 = ((state.rate - damping * state.rate) - half * w2 * state.y) + h * w2 * (0.5 * (state.a_y_last + a_y))
        det = (1.0 + damping) + half * half * w2
        return BodyRollState(state.initialised, ((1.0 + damping) * r0 + half * r1) / det,
                             (r1 - half * w2 * r0) / det, a_y)

    def stepped():
        next_state = branch(state.initialised != 0.0,
                            lambda: branch(h > 0.0, advanced,
                                           lambda: BodyRollState(state.initialised, state.y, state.rate, a_y)),
                            lambda: BodyRollState(1.0, a_y, 0.0, a_y))
        return next_state, next_state.y, next_state.rate

    return branch(omega == 0.0, lambda: (state, a_y, 0.0), stepped)


def body_roll_model_acceleration(state: BodyRollState, a_y: float, omega: float, damping_ratio: float) -> float:
    """d2y/dt2 [m/s4] at the state and the sample's a_y [m/s2] with the mode's w [rad/s] and damping ratio zeta
    [-]: w^2 (a_y - y) - 2 zeta w dy/dt; 0 without the roll mode (w = 0)."""
    return branch(omega == 0.0, lambda: 0.0,
                  lambda: (omega * omega) * (a_y - state.y) - ((2.0 * damping_ratio) * omega) * state.rate)


def oscillator_step(h: float, omega: float, zeta: float) -> tuple[float, float, float, float, float, float]:
    """One step h [s] of the trapezoidal rule (Tustin) for x'' = a - w^2 x - 2 zeta w x', section 5.6:
    (x, x') becomes M (x, x') + g a_mean with a_mean the input's mean over the step. Returns (m00, m01, m10,
    m11, g0, g1) [-, s, 1/s, -, s2, s]. Closed form of (I - h A / 2)^-1 (I + h A / 2), A = [[0, 1], [-w^2,
    -2 zeta w]]: stable for any step."""
    half, w2 = 0.5 * h, omega * omega
    damping = h * zeta * omega  # h zeta w
    inverse = 1.0 / ((1.0 + damping) + half * half * w2)  # 1 / det
    m01 = h * inverse
    return (((1.0 + damping) - half * half * w2) * inverse, m01, -(h * w2) * inverse,
            ((1.0 - damping) - half * half * w2) * inverse, (half * h) * inverse, m01)


class ModeFilterState(NamedTuple):
    """One axle's spring-force sum or difference on its suspension's motion (`suspension_mode_step`): the
    sum's units first, the difference's after "|"; the default is the state before the first sample."""

    initialised: Annotated[float, "-"] = 0.0  # 1.0 once the first sample was taken
    x: Annotated[tuple, "m | rad, m/s | rad/s, N | N/(m/s2), N/s | N, N/s2 | N/s"] = (0.0,) * 5  # (e, de/dt, c)
    P: Annotated[tuple, "products of x's units"] = (0.0,) * 15  # covariance, upper entries row by row
    last_measurement: Annotated[float, "N"] = 0.0  # the last new frame's z
    held_time: Annotated[float, "s"] = 0.0         # since the last new frame
    after_outlier: Annotated[float, "-"] = 0.0     # 1.0 if the last new frame was an outlier
    input_last: Annotated[float, "m/s2 | rad/s2"] = 0.0  # the previous sample's a
    mean_square: Annotated[float, "(m/s2)2 | (rad/s2)2"] = 0.0  # <a^2>
    unmodelled_mean_square: Annotated[float, "(m/s2)2 | (rad/s2)2"] = 0.0  # <b^2>


# F: the mode's step M on (e, de/dt), Fe = [[1, fa, fb], [0, 1, fc], [0, 0, 1]] on c; or Fe alone
# Q: the mode's on (e, de/dt), then the c states' upper triangle
_WITH_MODE = TransitionShape(5, {0: (0, 1), 1: (0, 1), 2: (2, 3, 4), 3: (3, 4)}, ones=((2, 2), (3, 3)),
                             noise=(0, 1, 5, 9, 10, 11, 12, 13, 14))
_WITHOUT_MODE = TransitionShape(5, {2: (2, 3, 4), 3: (3, 4)}, ones=((2, 2), (3, 3)), noise=(9, 10, 11, 12, 13, 14))
_SPRINGS = Measurement(5, (0, 2, 3))  # z = k e + u0 c0 + u1 c1 + noise


def mode_value(state: ModeFilterState, stiffness: float, regressors: tuple[float, float]) -> float:
    """k e + u0 c0 + u1 c1 [N] at the state."""
    x = state.x
    return (stiffness * x[0] + regressors[0] * x[2]) + regressors[1] * x[3]


def suspension_mode_step(state: ModeFilterState, h: float, z: float, a: float, stiffness: float, omega: float,
                         zeta: float, regressors: tuple[float, float], unmodelled: float, start, transition,
                         process_noise, extras_start, noise: float, hold_max: float, outlier_limit: float,
                         input_error: float, unmodelled_error: float) -> tuple[ModeFilterState, float]:
    """Kalman filter of one axle's spring-force sum or difference on its suspension's motion (section 5.6).

    States x = (e, de/dt, c0, c1, c2): e [m or rad] the relative deflection (axle minus body) that the axle
    accelerometers drive through the body's mode,

        d2e/dt2 = a - w^2 e - 2 zeta w de/dt + noise,

    a [m/s2 or rad/s2] the axle's measured heave or roll acceleration, w [rad/s] and zeta [-] the body's mode
    on the springs; and three states c the measurement takes beside `stiffness` e, which the model
    (`spring_sum_step`, `spring_difference_step`) defines: their values at the first sample (`start`), their
    transition (fa, fb, fc) of Fe = [[1, fa, fb], [0, 1, fc], [0, 0, 1]] and the six upper entries of their
    process noise over h (`process_noise`), their variances at the first sample (`extras_start`). The
    measurement is z = k e + u0 c0 + u1 c1 (k [N/m or N/rad] the springs' stiffness, (u0, u1) the model's
    `regressors`), on new frames only (`is_held_frame`), an outlier (`is_outlier`, further than
    `outlier_limit` [N]) only predicted over. The mode's noise intensity is (eps_a^2 <a^2> + eps_b^2 <b^2>) / w
    [unit^2/s3], <.> the running mean square over MEAN_SQUARE_TIME: a model error in proportion to what drives
    the mode (eps_a `input_error`) and to an acceleration b [unit/s2] the mode does not take as input (eps_b
    `unmodelled_error`, b `unmodelled`; the body's roll with a_y for a roll mode, section 5.7), nothing on a
    smooth road driven straight. With w = 0 or k = 0 the mode is off (e = 0) and the filter is the c states'
    model of z. P is held as its 15 upper entries row by row; scalar arithmetic, plain floats in the Python
    FMU; the native FMU's C is generated from it.

    The measurement z [N] and the axle's acceleration a sampled h [s] after the previous sample, with the
    springs' stiffness k, the mode's w [rad/s] and zeta [-], noise [N] (of z, 1 sigma) and hold_max [s] as
    section 4.5. Returns the next state and k e + u0 c0 + u1 c1 [N] after the step.
    """
    def started():
        rate_deviation = MODE_START_DEVIATION * omega
        v0, v1, v2 = extras_start
        return ModeFilterState(1.0, (0.0, 0.0) + tuple(start),
                               (MODE_START_DEVIATION * MODE_START_DEVIATION, 0.0, 0.0, 0.0, 0.0,
                                rate_deviation * rate_deviation, 0.0, 0.0, 0.0,
                                v0, 0.0, 0.0, v1, 0.0, v2),
                               z, 0.0, 0.0, a, a * a, unmodelled * unmodelled)

    def advanced():
        weight = h / (MEAN_SQUARE_TIME + h)
        mean_square = state.mean_square + (a * a - state.mean_square) * weight
        unmodelled_mean_square = state.unmodelled_mean_square + (
            unmodelled * unmodelled - state.unmodelled_mean_square) * weight
        fa, fb, fc = transition
        q22, q23, q24, q33, q34, q44 = process_noise
        extras = ((ONE, fa, fb), (ONE, fc))  # Fe on the c states
        extras_noise = (q22, q23, q24, q33, q34, q44)
        e, rate, c0, c1, c2 = state.x
        moved_extras = ((c0 + fa * c1) + fb * c2, c1 + fc * c2, c2)

        def with_mode():
            # the mode: (e, de/dt) = M (e, de/dt) + g a_mean, a_mean the input's mean over the step
            m00, m01, m10, m11, g0, g1 = oscillator_step(h, omega, zeta)
            a_mean = 0.5 * (state.input_last + a)
            q = ((input_error * input_error) * mean_square
                 + (unmodelled_error * unmodelled_error) * unmodelled_mean_square) / omega
            h2 = h * h
            Q = (q * (h2 * h / 3.0), q * (h2 / 2.0), q * h) + extras_noise
            moved = ((m00 * e + m01 * rate) + g0 * a_mean, (m10 * e + m11 * rate) + g1 * a_mean) + moved_extras
            return kalman_predict(state.x, state.P, _WITH_MODE, ((m00, m01), (m10, m11)) + extras, Q, moved)

        def without_mode():  # w = 0 or k = 0: e and de/dt kept as they are
            return kalman_predict(state.x, state.P, _WITHOUT_MODE, extras, extras_noise, (e, rate) + moved_extras)

        x, P = branch(logical_and(omega > 0.0, stiffness != 0.0), with_mode, without_mode)
        held_time = state.held_time + h

        def measured():
            # the measurement z = k e + u0 c0 + u1 c1 + noise
            PH, s, innovation = kalman_innovation(x, P, _SPRINGS, (stiffness,) + tuple(regressors), z,
                                                  noise * noise)
            outlier = is_outlier(innovation, outlier_limit, state.after_outlier)
            x_new, P_new = branch(outlier, lambda: (x, P), lambda: kalman_scalar_update(x, P, PH, s, innovation))
            return x_new, P_new, z, 0.0, flag(outlier)

        x, P, last_measurement, held_time, after_outlier = branch(
            is_held_frame(z, state.last_measurement, held_time, hold_max),
            lambda: (x, P, state.last_measurement, held_time, state.after_outlier), measured)
        return ModeFilterState(state.initialised, x, P, last_measurement, held_time, after_outlier, a, mean_square,
                               unmodelled_mean_square)

    def kept():  # h = 0: the sample only becomes the previous input
        return ModeFilterState(state.initialised, state.x, state.P, state.last_measurement, state.held_time,
                               state.after_outlier, a, state.mean_square, state.unmodelled_mean_square)

    next_state = branch(state.initialised != 0.0, lambda: branch(h > 0.0, advanced, kept), started)
    return next_state, mode_value(next_state, stiffness, regressors)


def spring_sum_step(state: ModeFilterState, h: float, z: float, a: float, stiffness: float, omega: float,
                    zeta: float, q: float, extras_start, noise: float, hold_max: float,
                    outlier_limit: float) -> tuple[ModeFilterState, float]:
    """One axle's spring-force sum S = F_s_l + F_s_r [N] (section 5.6): the heave mode plus c = (S_b, dS_b/dt,
    d2S_b/dt2), what the body's own motion (pitch, the payload, a grade) puts on the springs, with white
    d3S_b/dt3 of intensity `q` [N2/s5] (section 4.5's constant-jerk model). Regressors (1, 0), the mode's
    input error MODE_INPUT_ERROR; the other arguments and the result as `suspension_mode_step`."""
    h2 = h * h
    h3 = h2 * h
    return suspension_mode_step(state, h, z, a, stiffness, omega, zeta, SUM_REGRESSORS, 0.0, (z, 0.0, 0.0),
                                (h, 0.5 * h2, h),
                                (q * (h3 * h2 / 20.0), q * (h2 * h2 / 8.0), q * (h3 / 6.0), q * (h3 / 3.0),
                                 q * (h2 / 2.0), q * h),
                                extras_start, noise, hold_max, outlier_limit, MODE_INPUT_ERROR, 0.0)


def spring_difference_step(state: ModeFilterState, h: float, z: float, a: float, stiffness: float, omega: float,
                           zeta: float, y: float, unmodelled: float, q_gain: float, q_level: float, q_rate: float,
                           extras_start, noise: float, hold_max: float, outlier_limit: float,
                           input_error: float = MODE_INPUT_ERROR,
                           unmodelled_error: float = 0.0) -> tuple[ModeFilterState, float]:
    """One axle's spring-force difference D = F_s_l - F_s_r [N] (section 5.6): the roll mode plus
    c = (G [N/(m/s2)], r [N], dr/dt [N/s]) of D = k e + G y + r, y [m/s2] the body's roll mode's response to a_y
    (`body_roll_model_step`); G a random walk of intensity `q_gain` [N2/(m/s2)2/s], r one of `q_level` [N2/s]
    plus the integral of dr/dt, a random walk of `q_rate` [N2/s3]. Regressors (y, 1); the other arguments and
    the result as `suspension_mode_step`."""
    h2 = h * h
    return suspension_mode_step(state, h, z, a, stiffness, omega, zeta, (y, 1.0), unmodelled, (0.0, z, 0.0),
                                (0.0, 0.0, h),
                                (q_gain * h, 0.0, 0.0, q_level * h + q_rate * (h2 * h / 3.0), q_rate * (h2 / 2.0),
                                 q_rate * h),
                                extras_start, noise, hold_max, outlier_limit, input_error, unmodelled_error)


def lateral_roll_share(difference: ModeFilterState, roll_k: float) -> float:
    """The relative roll per unit of the roll mode's y [rad/(m/s2)], G / kappa (section 5.7): the difference
    filter's gain G [N/(m/s2)] over the springs' roll stiffness kappa = 2 k_s l_s [N/rad]; 0 without it."""
    return branch(roll_k != 0.0, lambda: difference.x[2] / roll_k, lambda: 0.0)


def body_roll_acceleration(difference: ModeFilterState, omega: float, zeta: float) -> float:
    """What an axle's roll mode gives the body [rad/s2] (section 5.7): w^2 e + 2 zeta w de/dt, the body's roll mode's
    w [rad/s] and zeta [-], the difference filter's relative roll e [rad] and its rate."""
    return omega * omega * difference.x[0] + 2.0 * zeta * omega * difference.x[1]


class SpringTrackerState(NamedTuple):
    """The spring force tracking's filters (`spring_tracker_step`), front then rear; the default is the state
    before the first sample."""

    sums: Annotated[tuple, "-"] = (ModeFilterState(), ModeFilterState())              # spring_sum_step
    differences: Annotated[tuple, "-"] = (ModeFilterState(), ModeFilterState())       # the forces' roll modes
    body_differences: Annotated[tuple, "-"] = (ModeFilterState(), ModeFilterState())  # the body's roll modes
    roll: Annotated[BodyRollState, "-"] = BodyRollState()                             # body_roll_model_step


class RollReference(NamedTuple):
    """What `roll_frequency` takes from the parameters (`roll_reference`)."""

    exists: Annotated[float, "-"] = 0.0          # 1.0 if the parameters' roll frequency and margin are positive
    margin: Annotated[float, "N.m/rad"] = 0.0    # K - m_s g h_s at the parameters
    inertia: Annotated[float, "kg.m2"] = 0.0     # the roll inertia (K - m_s g h_s) / (2 pi f0)^2
    gyration_square: Annotated[float, "m2"] = 0.0  # the body's squared roll radius of gyration about its CG


class SpringConstants(NamedTuple):
    """What the spring tracking computes once from the parameters and settings (`spring_constants`)."""

    static_spring_loads: Annotated[tuple, "N"] = (0.0, 0.0)  # front, rear: where the damper time constants hold
    pair_noise: Annotated[float, "N"] = 0.0  # of the sum and of the difference of two readings, 1 sigma
    roll_reference: Annotated[RollReference, "-"] = RollReference()


def damper_time_constants_at(vehicle: VehicleParameters, spring_loads, static_loads=None) -> tuple[float, float]:
    """The damper time constants tau (front, rear) [s] at the spring loads `spring_loads` (front,
    rear) [N], the payload adaptation's (section 5.6): the parameters' at the parameters' static
    spring loads (`static_loads`, computed unless given), with the inverse square root of the load (the
    springs levelled to the load, the dampers keeping their damping ratio)."""
    statics = static_spring_loads(vehicle) if static_loads is None else static_loads

    def at(tau, static, load):
        return branch(static > 0.0, lambda: tau * sqrt(static / load), lambda: tau)

    return (at(vehicle.damper_time_constant_f, statics[0], spring_loads[0]),
            at(vehicle.damper_time_constant_r, statics[1], spring_loads[1]))


def roll_stiffness_ratios_at(vehicle: VehicleParameters, spring_loads, static_loads=None) -> tuple[float, float]:
    """The roll stiffness ratios q = k_arb / (2 k_s l_s^2) (front, rear) [-] at the spring loads `spring_loads`
    (front, rear) [N], the payload adaptation's (section 5.5): the parameters' at the parameters' static spring
    loads S_0 (`static_loads`, computed unless given), q_0 S_0 / S elsewhere (a steel anti-roll bar keeps its
    stiffness while the air springs, levelled to their load, stiffen in proportion to it); the parameters' if a
    load is not positive."""
    statics = static_spring_loads(vehicle) if static_loads is None else static_loads

    def at(q, static, load):
        return branch(logical_and(static > 0.0, load > 0.0), lambda: q * (static / load), lambda: q)

    return (at(vehicle.roll_stiffness_ratio_f, statics[0], spring_loads[0]),
            at(vehicle.roll_stiffness_ratio_r, statics[1], spring_loads[1]))


def spring_stiffnesses(vehicle: VehicleParameters, spring_loads) -> tuple[float, float]:
    """Both springs' heave stiffness per axle (front, rear) [N/m], 2 k_s = 2 (2 pi f)^2 (S / 2) / g (section
    5.7): the `spring_frequency_*` f [Hz] at the spring loads S (front, rear) [N]."""
    omega_f = 2.0 * math.pi * vehicle.spring_frequency_f
    omega_r = 2.0 * math.pi * vehicle.spring_frequency_r
    return ((omega_f * omega_f) * fmax(spring_loads[0], 0.0) / GRAVITY,
            (omega_r * omega_r) * fmax(spring_loads[1], 0.0) / GRAVITY)


def body_lever_arms(vehicle: VehicleParameters, spring_loads) -> tuple[float, float]:
    """The sprung CG's distances behind the front axle and ahead of the rear one [m] (section 5.7), d_f = L S_r /
    (S_f + S_r), d_r = L - d_f, from the spring loads S (front, rear) [N], both > 0."""
    wheelbase = vehicle.l_f + vehicle.l_r
    d_f = wheelbase * spring_loads[1] / (spring_loads[0] + spring_loads[1])
    return d_f, wheelbase - d_f


def _has_pitch(spring_loads, pitch_inertia: float):
    """The body's pitch is modelled: pitch inertia and both spring loads positive."""
    return logical_and(logical_and(pitch_inertia > 0.0, spring_loads[0] > 0.0), spring_loads[1] > 0.0)


def body_compliance(vehicle: VehicleParameters, spring_loads, pitch_inertia: float) -> tuple[float, float, float]:
    """What a force on the springs of one axle does to the sprung body above each axle (section 5.7): the
    own-mode factors (c_ff m_f, c_rr m_r) [-] and the cross compliance c_fr [1/kg] of the body in heave and
    pitch, c_ii = 1 / m_s + d_i^2 / I_y, c_fr = 1 / m_s - d_f d_r / I_y, with the sprung mass m_s = (S_f +
    S_r) / g, its CG's distances d_f, d_r from the axles (`body_lever_arms`) and m_i = S_i / g the axles'
    shares, from the spring loads S (front, rear) [N]; `pitch_inertia` I_y [kg.m2]. Without it (or without
    loads), (1, 1, 0): each axle's springs carry a body of their own."""
    def with_pitch():
        front, rear = spring_loads
        d_f, d_r = body_lever_arms(vehicle, spring_loads)  # m
        inverse_mass = GRAVITY / (front + rear)            # 1/kg
        return ((inverse_mass + (d_f * d_f) / pitch_inertia) * (front / GRAVITY),
                (inverse_mass + (d_r * d_r) / pitch_inertia) * (rear / GRAVITY),
                inverse_mass - (d_f * d_r) / pitch_inertia)

    return branch(_has_pitch(spring_loads, pitch_inertia), with_pitch, lambda: (1.0, 1.0, 0.0))


def roll_stiffnesses(vehicle: VehicleParameters, heave_stiffness, ratios) -> tuple[float, float]:
    """The axles' roll stiffnesses (1 + q) 2 k_s l_s^2 [N.m/rad], front and rear, from the springs' heave stiffness
    2 k_s (front, rear) [N/m] (`spring_stiffnesses`), the anti-roll bars' share q (front, rear) [-] included
    (`ratios`, `roll_stiffness_ratios_at` the same spring loads; section 5.7)."""
    v = vehicle
    return ((1.0 + ratios[0]) * ((heave_stiffness[0] * v.l_s_f) * v.l_s_f),
            (1.0 + ratios[1]) * ((heave_stiffness[1] * v.l_s_r) * v.l_s_r))


def roll_margin(vehicle: VehicleParameters, spring_loads, roll_lever: float,
                stiffness: float | None = None) -> tuple[float, float]:
    """The body's roll stiffness less its gravity moment, K - m_s g h_s [N.m/rad], and its sprung mass m_s [kg]
    (section 5.5): K [N.m/rad] the sum of `roll_stiffnesses` with the springs levelled to the spring loads S
    (front, rear) [N] (computed unless given as `stiffness`), m_s = (S_f + S_r) / g, h_s = `roll_lever` [m]."""
    if stiffness is None:
        front, rear = roll_stiffnesses(vehicle, spring_stiffnesses(vehicle, spring_loads),
                                       roll_stiffness_ratios_at(vehicle, spring_loads))
        stiffness = front + rear
    sprung = (spring_loads[0] + spring_loads[1]) / GRAVITY
    return stiffness - (sprung * GRAVITY) * roll_lever, sprung


def roll_reference(vehicle: VehicleParameters) -> RollReference:
    """What `roll_frequency` takes from the parameters (section 5.5): at their static spring loads and
    `roll_lever`, the margin K - m_s g h_s [N.m/rad] (`roll_margin`), the roll inertia I = margin / (2 pi f0)^2
    [kg.m2] that their `body_roll_frequency` f0 implies, and the body's squared roll radius of gyration about
    its CG, k^2 = I_xx / m_s = (I - m_s h_s^2 + (m_s h_s)^2 / m) / m_s [m2]; `exists` 0 (and the rest 0) if f0
    or the margin is not positive."""
    v = vehicle
    f0 = v.body_roll_frequency  # Hz

    def with_frequency():
        margin, sprung = roll_margin(v, static_spring_loads(v), v.roll_lever)

        def with_margin():
            omega = 2.0 * math.pi * f0
            inertia = margin / (omega * omega)
            moment = sprung * v.roll_lever  # kg.m
            own = (inertia - moment * v.roll_lever) + (moment * moment) / (sprung + (v.m_a_f + v.m_a_r))  # I_xx
            return RollReference(1.0, margin, inertia, own / sprung)

        return branch(margin > 0.0, with_margin, RollReference)

    return branch(f0 > 0.0, with_frequency, RollReference)


def spring_constants(vehicle: VehicleParameters, tracking: SpringTracking) -> SpringConstants:
    """What `spring_tracker_step` takes from the parameters and the tracking's settings once: the
    parameters' static spring loads, the noise sqrt(2) noise_F_s of a spring-force sum or difference and
    `roll_reference`."""
    return SpringConstants(static_spring_loads(vehicle), math.sqrt(2.0) * tracking.noise_F_s,
                           roll_reference(vehicle))


def roll_frequency(vehicle: VehicleParameters, spring_loads, roll_lever: float, stiffness: float | None = None,
                   constants: SpringConstants | None = None) -> float:
    """The body's roll frequency [Hz] at the spring loads S (front, rear) [N] and the roll lever h_s [m] the
    payload adaptation weighs (section 5.5): f = sqrt((K - m_s g h_s) / I) / (2 pi), I = k^2 m_s + m_s h_s^2 -
    (m_s h_s)^2 / m (`roll_margin`; m = m_s + m_a_f + m_a_r), the roll radius of gyration k the parameters'
    `body_roll_frequency` f0 implies (`roll_reference`). The margin and I each at least INERTIA_FLOOR of their
    values at the parameters. f0 itself at the parameters' loads and lever, or without a reference. `stiffness`
    [N.m/rad]: K at these loads, if the caller has it (`roll_margin`); `constants`: `spring_constants`, computed
    unless given (only the parameters' part is read)."""
    v = vehicle
    if constants is None:
        reference, statics = roll_reference(v), static_spring_loads(v)
    else:
        reference, statics = constants.roll_reference, constants.static_spring_loads

    def adapted():
        margin, sprung = roll_margin(v, spring_loads, roll_lever, stiffness)
        moment = sprung * roll_lever  # kg.m
        inertia = ((reference.gyration_square * sprung + moment * roll_lever)
                   - (moment * moment) / (sprung + (v.m_a_f + v.m_a_r)))
        margin = fmax(margin, INERTIA_FLOOR * reference.margin)
        inertia = fmax(inertia, INERTIA_FLOOR * reference.inertia)
        return v.body_roll_frequency * sqrt((margin * reference.inertia) / (reference.margin * inertia))

    at_parameters = logical_and(logical_and(spring_loads[0] == statics[0], spring_loads[1] == statics[1]),
                                roll_lever == v.roll_lever)
    return branch(logical_or(reference.exists == 0.0, at_parameters), lambda: v.body_roll_frequency, adapted)


def heave_forces(state: SpringTrackerState, heave_stiffness, taus) -> tuple[float, float]:
    """The heave modes' spring and damper forces K (e + tau de/dt) [N], front and rear, at the filters' states,
    from the springs' stiffness K [N/m] and the dampers' tau [s] (section 5.7)."""
    front, rear = state.sums
    return (heave_stiffness[0] * (front.x[0] + taus[0] * front.x[1]),
            heave_stiffness[1] * (rear.x[0] + taus[1] * rear.x[1]))


def pitch_acceleration(vehicle: VehicleParameters, state: SpringTrackerState, spring_loads, pitch_inertia: float,
                       heave_stiffness, taus) -> float:
    """The body's pitch acceleration [rad/s2, nose down positive] the heave modes' springs and dampers give
    (section 5.7): (d_r dF_r - d_f dF_f) / I_y, dF = K (e + tau de/dt) at the tracker's `state`; 0
    without the pitch inertia I_y [kg.m2] or the spring loads (front, rear) [N]. `heave_stiffness` K [N/m]
    and the dampers' `taus` [s], front and rear."""
    def with_pitch():
        d_f, d_r = body_lever_arms(vehicle, spring_loads)  # m
        forces = heave_forces(state, heave_stiffness, taus)  # N
        return (d_r * forces[1] - d_f * forces[0]) / pitch_inertia

    return branch(_has_pitch(spring_loads, pitch_inertia), with_pitch, lambda: 0.0)


def spring_tracker_step(state: SpringTrackerState, constants: SpringConstants, h: float, springs, a_y: float,
                        axle_accelerations, loads, spring_loads, pitch_inertia: float, roll_lever: float | None,
                        vehicle: VehicleParameters, tracking: SpringTracking, kalman: KalmanDifferentiator) -> tuple:
    """The four spring forces [N] between their frames (section 5.6), per axle sum and difference, with the
    dampers' forces and the body's roll acceleration that the same states give. Each axle's difference has
    two filters of the same model (section 5.7): `differences`, which trust the measured roll of the axle between
    frames, give the spring forces and the dampers; `body_differences`, which follow the frames, the body's roll
    acceleration. The filters' intensities (`tracking`'s q_F_s_sum [1/s5], q_F_s_gain [s3/m2], q_F_s_level [1/s],
    q_F_s_rate [1/s3] per squared load), start variances and outlier limits scale with the axle loads given
    at each step (the payload adaptation's, section 5.5), so that one set of settings fits a truck
    empty or laden; the springs' stiffness follows the spring loads at the `spring_frequency_*`.

    The spring forces (fl, fr, rl, rr) [N], a_y [m/s2] and the axles' accelerations (a_z_f, a_z_r [m/s2],
    a_phi_f, a_phi_r [rad/s2]) sampled h [s] after the previous sample; `loads` (front, rear) [N]: the axle
    loads the filters scale with; `spring_loads` (front, rear) [N]: the spring loads the springs' stiffness
    and the modes' damping follow; `pitch_inertia` [kg.m2]: the sprung body's (all three the payload
    adaptation's); `roll_lever` [m]: the payload adaptation's, for the body's roll frequency (`roll_frequency`;
    None: the parameter's); `constants`: `spring_constants(vehicle, tracking)`; `kalman`: hold_max [s] as
    section 4.5. Returns the next state, the tracked spring forces (fl, fr, rl, rr) [N], the dampers' forces (sum front, sum rear, difference front, difference rear) [N], the
    body's roll acceleration [rad/s2] the roll modes and its roll with a_y give and its pitch acceleration
    [rad/s2, nose down positive] the heave modes give (section 5.7)."""
    v = vehicle
    taus = damper_time_constants_at(v, spring_loads, constants.static_spring_loads)
    heave_stiffness = spring_stiffnesses(v, spring_loads)
    levers = (v.l_s_f, v.l_s_r)
    ratios = roll_stiffness_ratios_at(v, spring_loads, constants.static_spring_loads)  # -, the bars at the loads
    # the axles' shares of the roll stiffness (1 + q) 2 k_s l_s^2, and what each roll mode gives the body
    # (w^2 e + 2 zeta w de/dt, rad/s2) at the states before this sample
    weights = roll_stiffnesses(v, heave_stiffness, ratios)
    stiffness_sum = weights[0] + weights[1]
    frequency = roll_frequency(v, spring_loads, v.roll_lever if roll_lever is None else roll_lever,
                               stiffness_sum, constants)  # Hz (5.5)
    roll_omega = 2.0 * math.pi * frequency  # rad/s
    roll_damping = body_roll_damping_ratio(v, spring_loads, taus, frequency)
    roll_state, roll, roll_rate = body_roll_model_step(state.roll, h, a_y, roll_omega, roll_damping)
    y_acceleration = body_roll_model_acceleration(roll_state, a_y, roll_omega, roll_damping)  # m/s4
    shares = branch(stiffness_sum > 0.0, lambda: (weights[0] / stiffness_sum, weights[1] / stiffness_sum),
                    lambda: (0.0, 0.0))
    forces_modes = [body_roll_acceleration(d, roll_omega, roll_damping) for d in state.differences]
    body_modes = [body_roll_acceleration(d, roll_omega, roll_damping) for d in state.body_differences]
    # the body's heave and pitch: each axle's heave mode takes the other axle's spring and damper force (at the
    # states before this sample) through the cross compliance, its own through c_ii (section 5.7)
    own_f, own_r, cross = body_compliance(v, spring_loads, pitch_inertia)
    heave_own = (sqrt(own_f), sqrt(own_r))  # 1 exactly without the pitch
    heave_forces_before = heave_forces(state, heave_stiffness, taus)  # N
    roll_ks = (heave_stiffness[0] * levers[0], heave_stiffness[1] * levers[1])  # N/rad, 2 k_s l_s
    # the filters start at this sample's own spring loads: before the first weighing the loads are the
    # parameters' (5.5), which may be another payload's
    start_springs = (springs[0] + springs[1], springs[2] + springs[3])  # N
    start_ratios = roll_stiffness_ratios_at(v, start_springs, constants.static_spring_loads)
    noise, hold_max = constants.pair_noise, kalman.hold_max
    out, sums, differences = [], [], []
    next_sums, next_differences, next_body_differences = [], [], []
    for axle, frequency in enumerate((v.spring_frequency_f, v.spring_frequency_r)):
        # the axle's filters for its load W (section 5.6)
        load = loads[axle]  # N
        roll_load = load / (1.0 + ratios[axle])  # N, W_roll: the springs' share of the roll moment's scale
        limit = OUTLIER_LOAD_SHARE * load        # N
        roll_square = roll_load * roll_load
        q_gain, q_level, q_rate = (tracking.q_F_s_gain * roll_square, tracking.q_F_s_level * roll_square,
                                   tracking.q_F_s_rate * roll_square)
        start_load = start_springs[axle] + (v.m_a_f, v.m_a_r)[axle] * GRAVITY  # N
        start_roll_load = start_load / (1.0 + start_ratios[axle])  # N
        gain_deviation = ROLL_GAIN_SCALE * start_roll_load / GRAVITY  # N/(m/s2)
        difference_start = (gain_deviation * gain_deviation, noise * noise, start_roll_load * start_roll_load)
        left, right = springs[2 * axle], springs[2 * axle + 1]
        heave_k = heave_stiffness[axle]  # N/m, 2 k_s
        roll_k = roll_ks[axle]  # N/rad, 2 k_s l_s
        own = heave_own[axle]
        heave_omega = (2.0 * math.pi * frequency) * own       # rad/s
        heave_zeta = (math.pi * frequency * taus[axle]) * own  # -
        total_state, total = spring_sum_step(
            state.sums[axle], h, left + right, axle_accelerations[axle] - cross * heave_forces_before[1 - axle],
            heave_k, heave_omega, heave_zeta, tracking.q_F_s_sum * load * load,
            (noise * noise, start_load * start_load, start_load * start_load),
            noise, hold_max, limit)
        # the roll mode: the body rolls with both axles, ROLL_COUPLING of the other's share an input (its
        # mode's acceleration before this sample), the rest of the body's stiffness and damping this mode's own;
        # the body's roll with a_y what the mode does not take (its G before this sample, this sample's y'';
        # section 5.7)
        coupling = ROLL_COUPLING * shares[1 - axle]
        roll_own = sqrt(1.0 - coupling)
        mode_omega, mode_zeta = roll_omega * roll_own, roll_damping * roll_own
        a_phi = axle_accelerations[2 + axle]  # rad/s2
        forces_before = state.differences[axle]
        forces_state, difference = spring_difference_step(
            forces_before, h, left - right, a_phi - coupling * forces_modes[1 - axle], roll_k, mode_omega, mode_zeta,
            roll, lateral_roll_share(forces_before, roll_k) * y_acceleration, q_gain, q_level, q_rate,
            difference_start, noise, hold_max, limit, FORCE_ROLL_INPUT_ERROR, FORCE_ROLL_LATERAL_ERROR)
        body_state, _ = spring_difference_step(
            state.body_differences[axle], h, left - right, a_phi - coupling * body_modes[1 - axle], roll_k,
            mode_omega, mode_zeta, roll, 0.0, q_gain, q_level, q_rate, difference_start, noise, hold_max, limit)
        next_sums.append(total_state)
        next_differences.append(forces_state)
        next_body_differences.append(body_state)
        out += [0.5 * (total + difference), 0.5 * (total - difference)]
        # the dampers push with tau times the springs' rate (section 3.2): the heave mode's rate, and the
        # roll mode's with the rates of G y and r
        sums.append(taus[axle] * (heave_k * total_state.x[1]))
        G, rate = forces_state.x[2], forces_state.x[4]
        differences.append(taus[axle] * ((roll_k * forces_state.x[1] + G * roll_rate) + rate))
    next_state = SpringTrackerState(tuple(next_sums), tuple(next_differences), tuple(next_body_differences),
                                    roll_state)
    # the body's roll acceleration: the axles' roll modes and the roll with the lateral acceleration (the
    # relative roll G y / kappa, the axle not rolling with it), weighted by their shares of the roll stiffness
    body = [body_roll_acceleration(d, roll_omega, roll_damping)
            - lateral_roll_share(d, roll_ks[axle]) * y_acceleration for axle, d in enumerate(next_body_differences)]
    roll_acceleration = shares[0] * body[0] + shares[1] * body[1]
    return (next_state, tuple(out), tuple(sums + differences), roll_acceleration,
            pitch_acceleration(v, next_state, spring_loads, pitch_inertia, heave_stiffness, taus))
