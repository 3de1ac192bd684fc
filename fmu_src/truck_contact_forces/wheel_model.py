"""The wheels' angular acceleration from the wheel speeds, the measured torques and a tyre model
(docs/method.md section 4.7).

The wheel and tyre filter is a Kalman filter for one axle's wheels with the states

    omega [rad/s], F [N], dF/dt [N/s], b [N],      F = (T - I_w domega/dt) / r_w,

F being the force the wheels' spin equation reacts at the contact (the longitudinal force plus
the rolling resistance, section 5.1). The spin equation and a first-order relaxation of the
tyres' slip give, with the slip stiffness C = c F_z and the relaxation length sigma:

    I_w domega/dt = T - r_w F,
    d2F/dt2 = w_n^2 (T / r_w - I_w a_x / r_w^2 + b - F) - (v / sigma) dF/dt + noise,
    w_n^2 = C r_w^2 / (sigma I_w),

where T [N.m] is the axle's measured torque, a_x [m/s2] the measured longitudinal acceleration
(the wheels' ground speed changes by about a_x), F_z [N] the axle's dynamic load, v [m/s] the speed and b
an offset, a random walk, for what a_x misses of the ground acceleration (a grade, an
accelerometer offset, the body-frame a_x's -r v_y in a curve). At a steady a_x the model's F is
the quasi-static T / r_w - I_w a_x / r_w^2 + b; after a torque step it follows the step as the
wheel and its tyre do, which a differentiator of the wheel speed alone cannot (it lags by its
own bandwidth while T steps at once). The noise on d2F/dt2 (`q` per squared axle load) lets F
leave the model where the tyre leaves its linear range, and the torque's noise (`noise_T`)
enters through the model. Each new CAN frame of the wheel speed is a measurement of omega; held
frames are not (section 4.5's rule).

The tyre's force follows its load (section 4.8): F = C kappa with C = c F_z, so at a given slip F
moves with F_z, dF/dt = (dF_z/dt / F_z) F + C dkappa/dt. Each step first scales F and dF/dt (and
their rows of P) by the ratio of the step's load to the last step's, then predicts at the new load.

Discretisation: the trapezoidal rule (Tustin) over the step, the torque and a_x held at the
sample's values; it is stable for any step and places the tyre mode's frequency 0.5-8 % low at
the 10 ms steps of the FMU on the bundled trucks.

`wheel_filter_step` takes a `WheelFilterState` and returns the next one. P is held as the upper
triangle of the symmetric 4 x 4 matrix, row by row (`kalman.packed_index`). Scalar arithmetic,
plain floats in the Python FMU; the native FMU's C is generated from it.
"""

from __future__ import annotations

from typing import Annotated, NamedTuple

from truck_contract.algebra import branch, fmax, logical_and, select

from .kalman import ONE, TransitionShape, fit_scale, innovation_fit, kalman_predict, kalman_scalar_update
from .observers import is_held_frame
from .payload import static_axle_loads
from .settings import KalmanDifferentiator, WheelModel
from .tuning import (INITIAL_FORCE_RATE, INITIAL_FORCE_SHARE, INITIAL_OFFSET_SHARE, MIN_LOAD_SHARE, MODEL_FIT_WINDOW,
                     TYRE_MODEL_MIN_SPEED)

STATE_COUNT = 4           # omega [rad/s], F [N], dF/dt [N/s], the offset b [N]


def wheel_filter_load(dynamic_load: float, static_load: float) -> float:
    """The axle load [N] a wheel filter takes (section 4.8): the dynamic one, at least MIN_LOAD_SHARE of the
    static one, so that a wheel that lifts does not scale its force to nothing and back."""
    floor = MIN_LOAD_SHARE * static_load
    return select(dynamic_load > floor, dynamic_load, floor)


def wheel_constants(wheel_inertia: float, wheel_radius: float, slip_stiffness: float,
                    relaxation_length: float) -> tuple[float, ...]:
    """The filter's constants of one axle: 1 / I_w [1/(kg.m2)], 1 / r_w [1/m], I_w / r_w^2 [kg],
    w_n^2 per axle load c r_w^2 / (sigma I_w) [1/(N.s2)], 1 / sigma [1/m], r_w / (2 I_w) [1/(kg.m)]."""
    return (1.0 / wheel_inertia, 1.0 / wheel_radius, wheel_inertia / (wheel_radius * wheel_radius),
            (slip_stiffness * wheel_radius * wheel_radius) / (relaxation_length * wheel_inertia),
            1.0 / relaxation_length, (0.5 * wheel_radius) / wheel_inertia)


def wheel_axle(vehicle, axle: int) -> tuple:
    """The wheel inertia I_w [kg.m2], wheel radius r_w [m], slip stiffness per load c [-] and relaxation
    length sigma [m] of the front (axle 0) or the rear (axle 1) axle."""
    if axle == 0:
        return vehicle.I_w_f, vehicle.r_w_f, vehicle.tyre_slip_stiffness_f, vehicle.tyre_relaxation_length_f
    return vehicle.I_w_r, vehicle.r_w_r, vehicle.tyre_slip_stiffness_r, vehicle.tyre_relaxation_length_r


class WheelAxle(NamedTuple):
    """One axle's wheel radius, its static load and its filter's constants (`wheel_constants`) at that load,
    computed once from the parameters (`wheel_axle_constants`)."""

    r_w: Annotated[float, "m"] = 0.0
    static_load: Annotated[float, "N"] = 0.0  # the parameters' static axle load, where their sigma holds
    inverse_inertia: Annotated[float, "1/(kg.m2)"] = 0.0
    inverse_radius: Annotated[float, "1/m"] = 0.0
    inertia_over_radius_squared: Annotated[float, "kg"] = 0.0
    stiffness_per_load: Annotated[float, "1/(N.s2)"] = 0.0
    inverse_sigma: Annotated[float, "1/m"] = 0.0
    half_radius_over_inertia: Annotated[float, "1/(kg.m)"] = 0.0


def wheel_axle_constants(vehicle, axle: int) -> WheelAxle:
    """The `WheelAxle` of the front (axle 0) or the rear (axle 1) axle."""
    wheel_inertia, wheel_radius, slip_stiffness, relaxation_length = wheel_axle(vehicle, axle)
    return WheelAxle(wheel_radius, static_axle_loads(vehicle)[axle],
                     *wheel_constants(wheel_inertia, wheel_radius, slip_stiffness, relaxation_length))


def wheel_constants_at_load(axle: WheelAxle, load: float) -> tuple:
    """The axle's `wheel_constants` with the relaxation length at the axle load [N]: sigma F_z / F_z0, F_z0 the
    parameters' static axle load, as a tyre's sigma = C / c_x follows its slip stiffness C = c F_z (4.7). The
    mode's w_n^2 keeps its value, its damping v / sigma does not. The parameters' own without a load."""
    ratio = branch(logical_and(load > 0.0, axle.static_load > 0.0), lambda: load / axle.static_load, lambda: 1.0)
    inverse_inertia, inverse_radius, inertia_over_radius_squared, stiffness_per_load, inverse_sigma, \
        half_radius_over_inertia = axle[2:]
    return (inverse_inertia, inverse_radius, inertia_over_radius_squared, stiffness_per_load / ratio,
            inverse_sigma / ratio, half_radius_over_inertia)


class WheelFilterState(NamedTuple):
    """Observer 4's filter of one axle's wheel speed, section 4.7; the default is the state before the
    first sample."""

    initialised: Annotated[float, "-"] = 0.0  # 1.0 once the first sample was taken
    x: Annotated[tuple, "rad/s, N, N/s, N"] = (0.0,) * STATE_COUNT  # omega, F, dF/dt, b
    P: Annotated[tuple, "products of x's units"] = (0.0,) * (STATE_COUNT * (STATE_COUNT + 1) // 2)
    # covariance of x, upper triangle row by row
    last_measurement: Annotated[float, "rad/s"] = 0.0  # the last new wheel speed
    held_time: Annotated[float, "s"] = 0.0             # since the last new wheel speed
    last_load: Annotated[float, "N"] = 0.0             # the axle load of the last step
    model_fit: Annotated[float, "-"] = 1.0  # mean normalised innovation squared over MODEL_FIT_WINDOW (1: it fits)


def quasi_static_force(torque: float, a_x: float, constants: tuple) -> float:
    """T / r_w - I_w a_x / r_w^2 [N]: F when the wheels' ground speed changes at a_x [m/s2], at the axle's
    torque T [N.m]; `constants` from `wheel_constants`."""
    _, inverse_radius, inertia_over_radius_squared = constants[:3]
    return torque * inverse_radius - inertia_over_radius_squared * a_x


def wheel_filter_follow_load(x: tuple, P: tuple, load: float, last_load: float) -> tuple[tuple, tuple]:
    """F and dF/dt, and their rows and columns of P, times load / last_load: the slip stiffness c F_z
    follows the axle load [N] (section 4.8); unchanged (times 1) without a load on either step."""
    ratio = branch(logical_and(last_load > 0.0, load > 0.0), lambda: load / last_load, lambda: 1.0)
    square = ratio * ratio
    # P times diag(1, r, r, 1) on both sides
    p00, p01, p02, p03, p11, p12, p13, p22, p23, p33 = P
    return ((x[0], x[1] * ratio, x[2] * ratio, x[3]),
            (p00, p01 * ratio, p02 * ratio, p03, p11 * square, p12 * square, p13 * ratio, p22 * square,
             p23 * ratio, p33))


# Phi, row by row: (1, f1, f2, f3), (0, a, c, a_b), (0, e, b, -e), (0, 0, 0, 1)
# Q: the torque's noise through the step's sensitivity g g^T on (omega, F, dF/dt), the white d2F/dt2 on (F, dF/dt),
# the offset's random walk
_TRANSITION = TransitionShape(STATE_COUNT, {0: (0, 1, 2, 3), 1: (1, 2, 3), 2: (1, 2, 3)}, ones=((0, 0),),
                              noise=(0, 1, 2, 4, 4, 5, 5, 7, 7, 9))


def wheel_filter_predict(x: tuple, P: tuple, h: float, torque: float, a_x: float, load: float, speed: float,
                         constants: tuple, model: WheelModel, trust: float = 1.0) -> tuple[tuple, tuple]:
    """x = Phi x + (input), P = Phi P Phi^T + Q, the trapezoidal rule over h [s] at the axle's torque
    [N.m], a_x [m/s2], the axle load [N] and the speed [m/s]; `constants` from `wheel_constants`,
    `model` noise_T [N.m], q_wheel_model [1/s3] and q_wheel_model_bias [1/s] (per squared axle load);
    `trust` [-] >= 1 scales q_wheel_model up where the model does not fit (`kalman.fit_scale`)."""
    inverse_inertia, inverse_radius, _, stiffness_per_load, inverse_sigma, half_radius_over_inertia = constants
    w = stiffness_per_load * select(load > 0.0, load, 0.0)  # w_n^2 [1/s2]; no load, no tyre stiffness
    half_hd = (0.5 * h) * (fmax(abs(speed), TYRE_MODEL_MIN_SPEED) * inverse_sigma)  # h d / 2, d = 2 zeta w_n [1/s]
    hw = h * w
    hh_w = (0.25 * h) * hw
    inverse_det = 1.0 / ((1.0 + half_hd) + hh_w)
    a = ((1.0 + half_hd) - hh_w) * inverse_det  # Phi_FF
    b = ((1.0 - half_hd) - hh_w) * inverse_det  # Phi_GG
    c = h * inverse_det                         # Phi_FG
    e = -hw * inverse_det                       # Phi_GF
    a_b = 1.0 - a                               # Phi_Fb, and -e is Phi_Gb
    k = half_radius_over_inertia * h            # omega's trapezoid on F
    # Phi, row by row: (1, f1, f2, f3), (0, a, c, a_b), (0, e, b, -e), (0, 0, 0, 1)
    f1, f2, f3 = -k * (1.0 + a), -k * c, -k * a_b
    deviation = x[1] - (quasi_static_force(torque, a_x, constants) + x[3])
    force = (x[1] - deviation) + (a * deviation + c * x[2])
    moved = ((x[0] + (h * torque) * inverse_inertia) - k * (x[1] + force), force, e * deviation + b * x[2], x[3])
    # the step's sensitivity to the torque [per N.m]: its noise enters as process noise
    g1 = a_b * inverse_radius
    g0, g2 = h * inverse_inertia - k * g1, -e * inverse_radius
    torque_variance = model.noise_T * model.noise_T
    q = ((model.q_wheel_model * trust) * load) * load       # white d2F/dt2 [N2/s3]
    q_offset = (model.q_wheel_model_bias * load) * load     # random walk of the offset [N2/s]
    Q = (torque_variance * (g0 * g0), torque_variance * (g0 * g1), torque_variance * (g0 * g2),
         torque_variance * (g1 * g1), q * ((h * h) * h / 3.0), torque_variance * (g1 * g2), q * (h * h / 2.0),
         torque_variance * (g2 * g2), q * h, q_offset * h)
    return kalman_predict(x, P, _TRANSITION, ((ONE, f1, f2, f3), (a, c, a_b), (e, b, -e)), Q, moved)


def wheel_filter_step(k: WheelFilterState, h: float, omega: float, torque: float, a_x: float, load: float,
                      speed: float, axle: WheelAxle, model: WheelModel,
                      kalman: KalmanDifferentiator) -> tuple[WheelFilterState, float]:
    """Take the sample measured h [s] after the previous one: omega [rad/s], the axle's torque [N.m],
    a_x [m/s2], the axle's dynamic load [N] (`wheel_filter_load`) and the speed [m/s]; `axle` the axle's
    wheel and tyre (`wheel_axle_constants`); `model` noise_omega [rad/s] and those of `wheel_filter_predict`;
    `kalman` hold_max [s] as section 4.5. Returns the next state and the estimate of domega/dt [rad/s2]
    = (T - r_w F) / I_w at the measured torque."""
    wheel_radius, constants = axle.r_w, wheel_constants_at_load(axle, load)
    speed_variance = model.noise_omega * model.noise_omega

    def started():
        x = (omega, quasi_static_force(torque, a_x, constants), 0.0, 0.0)
        P = (speed_variance, 0.0, 0.0, 0.0,
             (INITIAL_FORCE_SHARE * load) * (INITIAL_FORCE_SHARE * load), 0.0, 0.0,
             (INITIAL_FORCE_RATE * load) * (INITIAL_FORCE_RATE * load), 0.0,
             (INITIAL_OFFSET_SHARE * load) * (INITIAL_OFFSET_SHARE * load))
        return WheelFilterState(1.0, x, P, omega, 0.0, load, 1.0)

    def predicted():
        x, P = wheel_filter_follow_load(k.x, k.P, load, k.last_load)
        x, P = wheel_filter_predict(x, P, h, torque, a_x, load, speed, constants, model, fit_scale(k.model_fit))
        held_time = k.held_time + h
        return branch(is_held_frame(omega, k.last_measurement, held_time, kalman.hold_max),
                      lambda: WheelFilterState(1.0, x, P, k.last_measurement, held_time, load, k.model_fit),  # held
                      lambda: measured(x, P, held_time))

    def measured(x, P, frame_time):
        """The measurement omega = x[0] + noise, and the check of the model on its innovation."""
        innovation, variance = omega - x[0], P[0] + speed_variance
        x, P = kalman_scalar_update(x, P, P[0:STATE_COUNT], variance, innovation)
        return WheelFilterState(1.0, x, P, omega, 0.0, load,
                                innovation_fit(k.model_fit, innovation, variance, frame_time, MODEL_FIT_WINDOW))

    state = branch(k.initialised != 0.0, lambda: branch(h > 0.0, predicted, lambda: k), started)
    return state, (torque - wheel_radius * state.x[1]) * constants[0]
