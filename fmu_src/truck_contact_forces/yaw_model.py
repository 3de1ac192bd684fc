"""The yaw acceleration from the yaw rate and the single-track model (docs/method.md section 4.6).

The yaw filter is the Kalman differentiator of section 4.5 on the yaw rate (states r,
dr/dt, d2r/dt2, constant-jerk model) with four more states, the weights and offset of the single-track
relation

    dr/dt = w_kinematic s + w_relaxed s_relaxed - w_a_y a_y + b,     s = delta - L r / v,

where s [rad] is the kinematic slip-angle difference of the two axles, s_relaxed the same through
the tyres' first-order relaxation over RELAXATION_RADII wheel radii, L [m] the wheelbase and v
[m/s] the speed, b [rad/s2] an offset (a steering-angle offset, a gyro bias). The weights and the
offset are random walks the filter learns from the yaw rate itself; each new
CAN frame of the yaw rate at a speed of at least YAW_MODEL_MIN_SPEED gives, after the yaw-rate
measurement, a second scalar measurement: 0 = dr/dt - (w . regressors) - b, with the model's error
`noise_yaw_model` [rad/s2]. No tyre parameter is needed. The steering angle and a_y come in the same
VDC2 frame as the yaw rate. Observer 4 is this filter on the yaw rate, the wheel and tyre filters
of section 4.7 (or the super-twisting differentiator of section 4.2) on the wheel speeds.

`yaw_filter_step` takes a `YawFilterState` and returns the next one. P is held as the upper
triangle of the symmetric 7 x 7 matrix, row by row (`kalman.packed_index`). Scalar arithmetic,
plain floats in the Python FMU; the native FMU's C is generated from it.
"""

from __future__ import annotations

from typing import Annotated, NamedTuple

from truck_contract.algebra import branch, exp, logical_and

from .kalman import ONE, Measurement, TransitionShape, kalman_predict, kalman_scalar_measurement, packed_columns
from .observers import is_held_frame
from .settings import KalmanDifferentiator, YawModel
from .tuning import RELAXATION_RADII, YAW_MODEL_INITIAL_VARIANCES, YAW_MODEL_MIN_SPEED

STATE_COUNT = 7  # r [rad/s], dr/dt [rad/s2], d2r/dt2 [rad/s3], w_kinematic, w_relaxed [1/s2], w_a_y [rad/m], b [rad/s2]
_COLUMNS = packed_columns(STATE_COUNT)  # each column's positions in the packed P


class YawFilterState(NamedTuple):
    """Observer 4's filter of the yaw rate, section 4.6 (with `yaw_model` off: section 4.5's
    constant-jerk differentiator alone); the default is the state before the first sample."""

    initialised: Annotated[float, "-"] = 0.0  # 1.0 once the first sample was taken
    x: Annotated[tuple, "rad/s, rad/s2, rad/s3, 1/s2, 1/s2, rad/m, rad/s2"] = (0.0,) * STATE_COUNT
    # r, dr/dt, d2r/dt2, w_kinematic, w_relaxed, w_a_y, b
    P: Annotated[tuple, "products of x's units"] = (0.0,) * (STATE_COUNT * (STATE_COUNT + 1) // 2)
    # covariance of x, upper triangle row by row
    last_measurement: Annotated[float, "rad/s"] = 0.0  # the last new yaw rate
    held_time: Annotated[float, "s"] = 0.0             # since the last new yaw rate
    relaxed: Annotated[float, "rad"] = 0.0             # s_relaxed
    model_started: Annotated[float, "-"] = 0.0         # 1.0 once the model was measured; 0.0 below YAW_MODEL_MIN_SPEED


# F: the constant-jerk block [[1, h, h^2/2], [0, 1, h]] on (r, dr/dt, d2r/dt2); the rest random walks
# Q on (r, dr/dt, d2r/dt2)'s upper triangle, then the four random walks' variances
_TRANSITION = TransitionShape(STATE_COUNT, {0: (0, 1, 2), 1: (1, 2)}, ones=((0, 0), (1, 1)),
                              noise=(0, 1, 2, 7, 8, 13, 18, 22, 25, 27))
# the yaw rate r + noise, and the single-track relation 0 = dr/dt - (w . regressors) - b + noise
_YAW_RATE = Measurement(STATE_COUNT, (0,))
_SINGLE_TRACK = Measurement(STATE_COUNT, (1, 3, 4, 5, 6))


def yaw_filter_predict(x: tuple, P: tuple, h: float, model: YawModel,
                       kalman: KalmanDifferentiator) -> tuple[tuple, tuple]:
    """x = F x, P = F P F^T + Q over h [s]: F the constant-jerk block on (r, dr/dt, d2r/dt2), the weights
    and the offset random walks; kalman.q_r [rad2/s7] and the model's q_yaw_model_slip [1/s5], q_yaw_model_a_y
    [rad2/(m2 s)] and q_yaw_model_bias [rad2/s5] their intensities."""
    a, b = h, 0.5 * h * h
    h2 = h * h
    h3 = h2 * h
    q, q_slip = kalman.q_r, model.q_yaw_model_slip
    Q = (q * (h3 * h2 / 20.0), q * (h2 * h2 / 8.0), q * (h3 / 6.0), q * (h3 / 3.0), q * (h2 / 2.0), q * h,
         q_slip * h, q_slip * h, model.q_yaw_model_a_y * h, model.q_yaw_model_bias * h)
    return kalman_predict(x, P, _TRANSITION, ((ONE, a, b), (ONE, a)), Q)


def yaw_filter_step(k: YawFilterState, h: float, yaw_rate: float, delta: float, a_y: float, speed: float,
                    vehicle, model: YawModel, kalman: KalmanDifferentiator) -> tuple[YawFilterState, float]:
    """Take the sample measured h [s] after the previous one: yaw_rate [rad/s], delta [rad], a_y [m/s2],
    speed [m/s]. `vehicle` gives the wheelbase l_f + l_r [m] and the relaxation length RELAXATION_RADII
    mean wheel radii (r_w_f, r_w_r [m]); `kalman` q_r [rad2/s7], noise_r [rad/s], hold_max [s] as
    section 4.5; `model` yaw_model (the single-track measurement on or off), noise_yaw_model [rad/s2] and the
    intensities of `yaw_filter_predict`. Returns the next state and the estimate of dr/dt [rad/s2]."""
    noise_variance = kalman.noise_r * kalman.noise_r

    def started():
        """x = (yaw_rate, 0, ...), P diagonal: noise_r^2 and YAW_MODEL_INITIAL_VARIANCES."""
        P = [0.0] * len(k.P)
        P[0] = noise_variance
        for i, variance in enumerate(YAW_MODEL_INITIAL_VARIANCES, start=1):
            P[_COLUMNS[i][i]] = variance
        return YawFilterState(1.0, (yaw_rate,) + (0.0,) * (STATE_COUNT - 1), tuple(P), yaw_rate, 0.0,
                              k.relaxed, k.model_started)

    def predicted():
        x, P = yaw_filter_predict(k.x, k.P, h, model, kalman)
        held_time = k.held_time + h
        return branch(is_held_frame(yaw_rate, k.last_measurement, held_time, kalman.hold_max),
                      lambda: k._replace(x=x, P=P, held_time=held_time),  # a held frame (section 4.5)
                      lambda: measured(x, P, held_time))

    def measured(x, P, frame_time):
        """The measurement yaw_rate = r + noise (section 4.5), then the model's if it is on and v is at least
        YAW_MODEL_MIN_SPEED."""
        x, P = kalman_scalar_measurement(x, P, _YAW_RATE, (1.0,), yaw_rate, noise_variance)
        return branch(logical_and(model.yaw_model, speed >= YAW_MODEL_MIN_SPEED),
                      lambda: modelled(x, P, frame_time),
                      lambda: YawFilterState(1.0, x, P, yaw_rate, 0.0, k.relaxed, 0.0))

    def modelled(x, P, frame_time):
        """The second measurement 0 = dr/dt - (w . regressors) - b (section 4.6)."""
        wheelbase = vehicle.l_f + vehicle.l_r
        relaxation_length = RELAXATION_RADII * 0.5 * (vehicle.r_w_f + vehicle.r_w_r)
        slip = delta - wheelbase * yaw_rate / speed
        # s through the tyres' first-order relaxation over the frame's travel v dt (from s itself at the start)
        relaxed = branch(k.model_started != 0.0,
                         lambda: k.relaxed + (slip - k.relaxed) * (1.0 - exp(-speed * frame_time / relaxation_length)),
                         lambda: slip)
        # 0 = dr/dt - w_kinematic s - w_relaxed s_relaxed + w_a_y a_y - b
        x, P = kalman_scalar_measurement(x, P, _SINGLE_TRACK, (1.0, -slip, -relaxed, a_y, -1.0), 0.0,
                                         model.noise_yaw_model * model.noise_yaw_model)
        return YawFilterState(1.0, x, P, yaw_rate, 0.0, relaxed, 1.0)

    state = branch(k.initialised != 0.0, lambda: branch(h > 0.0, predicted, lambda: k), started)
    return state, state.x[1]
