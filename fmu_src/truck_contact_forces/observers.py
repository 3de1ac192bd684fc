"""Sliding-mode observers of the derivatives of the measured velocities (docs/method.md section 4).

Each observer differentiates a vector of measured velocities, one channel per component
with diagonal gains, from samples taken at the communication points. Two observers
(`ObserverSettings.observer`):

- first order (`Observer.FIRST_ORDER`), section 4.1 (paper section III.A, eq. (12)):
  dx_hat/dt = f_known + K sign(e), e = x - x_hat; derivative estimate f_known + K sign(e),
  optionally with the switching term low-pass filtered (equivalent output injection, tau_eq).
- super-twisting, section 4.2 (paper section III.B, eq. (15)):
  dx_hat/dt = [f_known +] z + lambda |e|^(1/2) sign(e), dz/dt = alpha sign(e); estimate
  [f_known +] z. Without the known input (`Observer.SUPER_TWISTING`, and observer 4's wheels) it
  is Levant's robust exact differentiator as in the paper; with it
  (`Observer.SUPER_TWISTING_KNOWN_INPUT`) it is the super-twisting observer of section 4.2.

Beside them, section 4.5: `kalman_differentiator_step`, a linear Kalman filter on one channel with a
constant-jerk model, whose gains follow from the noise level, the model's intensity and the
actual step. Observer 4, a Kalman filter on the yaw rate that adds the single-track model
(section 4.6) and on the wheel speeds the wheel and tyre filters of section 4.7 (or this module's
super-twisting differentiator), is put together in `estimator.py` from `yaw_model` and `wheel_model`.

Discretisation (section 4.3). Between two samples the measurement is interpolated linearly and
the interval may be split into `n_substeps`. Two schemes per sub-step of length h:

- implicit (default): backward Euler with the set-valued sign, solved in closed form
  (Acary & Brogliato 2010; Brogliato, Polyakov & Efimov, IEEE TAC 2020). With
  w = x_new - x_hat - h (f_mean [+ z]) the one-step problem has a unique solution: if
  |w| <= h K (first order) or h^2 alpha (super-twisting) the observer is on its sliding
  surface (e = 0, sign value w / threshold), otherwise sign(e) = sign(w) and |e| solves a
  linear (first order) or quadratic-in-sqrt|e| (super-twisting) equation. No numerical
  chattering at any step size; on the sliding surface the estimate is the mean slope over
  the step, so its error is that of a backward difference (h/2 times the second derivative).
- explicit: forward Euler with sign(e) at the start of the sub-step, the discretisation of
  the paper's figures; it chatters with amplitude K (first order) or alpha h (super-twisting).

Lead compensation (implicit scheme only, on by default in `ObserverSettings`): on the sliding
surface the implicit estimate of the unknown part of dx/dt is its mean over the last step,
which lags the sample by h/2. It is extrapolated to the sample time from the previous step's
mean, which removes the first-order error term (measured: paper scenario at 10 ms, lateral
force error 70 N without, 2 N with).

The known input f_known is averaged over a sub-step (trapezoid) in the implicit scheme and
taken at its start in the explicit one.

Each observer is a pure function of its state, `SlidingModeState` (one state for both kinds:
the fields of the other kind stay as they were), which the settings (`ObserverSettings`: the
observer, its discretisation, sub-steps, lead and gains) step from one sample to the next. The
number of sub-steps is a setting read at run time, so a sample is three functions, the loop over
the sub-steps left to the caller: `sliding_mode_substeps` (how many), `sliding_mode_substep`
(one of them), `sliding_mode_finish` (initialisation, lead, the sample kept for the next);
`sliding_mode_step` runs them on floats. The channels are few (three), so the arithmetic is
scalar, per channel through `map` over the channels' tuples, on floats in the Python FMU; the
native FMU's C is generated from this code (`truck_contract.algebra`: `branch` and `select`
where the C chooses at run time).
"""

from __future__ import annotations

import math
from itertools import repeat
from operator import add, sub
from typing import Annotated, NamedTuple

from truck_contract.algebra import branch, exp, flag, logical_and, logical_not, logical_or, select, sign, sqrt
from truck_contract.codes import Discretisation, Observer

from .kalman import ONE, Measurement, TransitionShape, kalman_innovation, kalman_predict, kalman_scalar_update
from .tuning import HOLD_TOLERANCE, INITIAL_DERIVATIVE_VARIANCE, INITIAL_RATE_VARIANCE

THREE = (0.0, 0.0, 0.0)  # one value per channel: yaw_rate, omega_f, omega_r


class SlidingModeState(NamedTuple):
    """A sliding-mode observer's state on the channels (yaw_rate [rad/s], omega_f, omega_r [rad/s]),
    first-order (4.1) or super-twisting (4.2); the default is the state before the first sample."""

    initialised: Annotated[float, "-"] = 0.0             # 1.0 once the first sample was taken
    x_last: Annotated[tuple, "rad/s"] = THREE            # last measurement
    f_last: Annotated[tuple, "rad/s2"] = THREE           # known input at the last sample
    x_hat: Annotated[tuple, "rad/s"] = THREE             # estimate of x
    derivative: Annotated[tuple, "rad/s2"] = THREE       # estimate of dx/dt
    sliding: Annotated[tuple, "-"] = THREE               # 1.0: on the sliding surface after the last step
    unknown_part: Annotated[tuple, "rad/s2"] = THREE     # derivative - f_known, before the lead
    h_last: Annotated[float, "s"] = 0.0                  # length of the last step
    switching: Annotated[tuple, "rad/s2"] = THREE        # first order: K sign(e)
    switching_filtered: Annotated[tuple, "rad/s2"] = THREE  # first order: after the tau_eq filter
    z: Annotated[tuple, "rad/s2"] = THREE                # super-twisting: estimate of dx/dt, or of its unknown part


def implicit_first_order_step(h: float, x_hat: float, x_new: float, f_mean: float, K: float):
    """Backward Euler of dx_hat/dt = f + K sign(x - x_hat) over h, closed form.

    Returns (x_hat_new, sign_value, sliding): sign_value in [-1, 1] is the selected element
    of Sgn(e_new); on the surface (|w| <= h K) e_new = 0 and sign_value = w / (h K); sliding
    is 1.0 on the surface, else 0.0.
    """
    w = x_new - x_hat - h * f_mean
    threshold = h * K

    def off_surface():
        sign_w = sign(w)
        return x_new - (w - threshold * sign_w), sign_w, 0.0

    return branch(abs(w) <= threshold, lambda: (x_new, w / threshold, 1.0), off_surface)


def implicit_super_twisting_step(h: float, x_hat: float, z: float, x_new: float, f_mean: float,
                                 alpha: float, lam: float):
    """Backward Euler of the super-twisting equations over h, closed form (section 4.2, 4.3).

    Solves e + h lambda |e|^(1/2) s + h^2 alpha s = w, s in Sgn(e), with
    w = x_new - x_hat - h (f_mean + z). Returns (x_hat_new, z_new, sliding), sliding 1.0 on the
    surface, else 0.0.
    """
    w = x_new - x_hat - h * (f_mean + z)
    threshold = h * h * alpha

    def off_surface():
        sign_w = sign(w)
        hl = h * lam
        root = 0.5 * (sqrt(hl * hl + 4.0 * (abs(w) - threshold)) - hl)  # sqrt|e|
        return x_new - sign_w * root * root, z + h * alpha * sign_w, 0.0

    return branch(abs(w) <= threshold, lambda: (x_new, z + w / h, 1.0), off_surface)  # e = 0, s = w / (h^2 alpha)


def _implicit_first_order_channel(h: float, x_hat: float, x_b: float, f_a: float, f_b: float, K: float):
    """One channel of an implicit first-order sub-step to (x_b, f_b) from f_a: (x_hat, K sign(e), sliding)."""
    x_hat_new, sign_value, sliding = implicit_first_order_step(h, x_hat, x_b, 0.5 * (f_a + f_b), K)
    return x_hat_new, K * sign_value, sliding


def _explicit_first_order_channel(h: float, x_hat: float, x_a: float, x_b: float, f_a: float, K: float):
    """One channel of an explicit first-order sub-step from (x_a, f_a) to x_b: (x_hat, K sign(e), sliding)."""
    x_hat_new = x_hat + h * (f_a + K * sign(x_a - x_hat))
    e = x_b - x_hat_new
    # explicit switching never rests on the surface: within one step's band
    return x_hat_new, K * sign(e), flag(abs(e) <= h * K)


def _explicit_super_twisting_channel(h: float, x_hat: float, z: float, x_a: float, x_b: float, f_start: float,
                                     alpha: float, lam: float):
    """One channel of an explicit super-twisting sub-step from x_a to x_b, f_start the known input at
    its start (or 0): (x_hat, z, sliding)."""
    e = x_a - x_hat
    sign_e = sign(e)
    x_hat_new = x_hat + h * (f_start + z + lam * sqrt(abs(e)) * sign_e)
    z_new = z + h * alpha * sign_e
    return x_hat_new, z_new, flag(abs(x_b - x_hat_new) <= h * h * alpha)


def _lerp(a: tuple, b: tuple, s: float) -> tuple:
    return tuple([ai + s * (bi - ai) for ai, bi in zip(a, b)])


def _mean(a: float, b: float) -> float:
    return 0.5 * (a + b)


def sliding_mode_substeps(state: SlidingModeState, h: float, settings) -> float:
    """How many sub-steps the sample h [s] after the last one takes: `settings.n_substeps` once
    initialised and if h > 0, else 0.0 (the first sample, a repeated one)."""
    return select(logical_and(state.initialised != 0.0, h > 0.0), settings.n_substeps * 1.0, 0.0)


def sliding_mode_substep(state: SlidingModeState, j: float, h: float, x: tuple, f: tuple,
                         settings) -> SlidingModeState:
    """Sub-step j (0, 1, ... n - 1, n = `settings.n_substeps`) of the interval from the last sample
    (`state.x_last`, `state.f_last`) to the sample `x` [rad/s] with the known input `f` [rad/s2]
    taken h [s] after it: the measurement and the known input interpolated linearly, the step h / n.
    The first-order observer (4.1) leaves z as it is, the super-twisting one (4.2) the switching terms."""
    n = settings.n_substeps
    h_sub, x_a, x_b, f_a, f_b = branch(
        n == 1, lambda: (h, state.x_last, x, state.f_last, f),
        lambda: (h / n, _lerp(state.x_last, x, j / n), _lerp(state.x_last, x, (j + 1) / n),
                 _lerp(state.f_last, f, j / n), _lerp(state.f_last, f, (j + 1) / n)))
    implicit = settings.discretisation == Discretisation.IMPLICIT
    H = repeat(h_sub)

    def first_order():
        K = settings.gains.K
        x_hat, switching, sliding = zip(*branch(
            implicit, lambda: tuple(map(_implicit_first_order_channel, H, state.x_hat, x_b, f_a, f_b, K)),
            lambda: tuple(map(_explicit_first_order_channel, H, state.x_hat, x_a, x_b, f_a, K))))
        tau_eq = settings.gains.tau_eq

        def filtered():
            decay = exp(-h_sub / tau_eq)  # exact discretisation of the first-order lag
            return tuple([decay * v_f + (1.0 - decay) * v for v_f, v in zip(state.switching_filtered, switching)])

        switching_filtered = branch(tau_eq > 0.0, filtered, lambda: switching)
        return SlidingModeState(state.initialised, state.x_last, state.f_last, x_hat,
                                tuple(map(add, f_b, switching_filtered)), sliding, state.unknown_part, state.h_last,
                                switching, switching_filtered, state.z)

    def super_twisting():
        known = settings.observer == Observer.SUPER_TWISTING_KNOWN_INPUT  # else the differentiator: no f
        alpha, lam = settings.gains.alpha, settings.gains.lambda_
        x_hat, z, sliding = zip(*branch(
            implicit, lambda: tuple(map(implicit_super_twisting_step, H, state.x_hat, state.z, x_b,
                                        select(known, tuple(map(_mean, f_a, f_b)), THREE), alpha, lam)),
            lambda: tuple(map(_explicit_super_twisting_channel, H, state.x_hat, state.z, x_a, x_b,
                              select(known, f_a, THREE), alpha, lam))))
        return SlidingModeState(state.initialised, state.x_last, state.f_last, x_hat,
                                tuple(map(add, select(known, f_b, THREE), z)), sliding, state.unknown_part,
                                state.h_last, state.switching, state.switching_filtered, z)

    return branch(settings.observer == Observer.FIRST_ORDER, first_order, super_twisting)


def sliding_mode_finish(state: SlidingModeState, h: float, x: tuple, f: tuple, settings) -> SlidingModeState:
    """The rest of the sample `x` [rad/s], known input `f` [rad/s2], h [s] after the last one, after
    its sub-steps: the first sample initialises x_hat on x (the estimate is f, or z = 0 for the pure
    differentiator); a later one (h > 0) gets the lead compensation; the sample is kept for the next."""
    s = state

    def first_sample():
        uses_known_input = logical_or(settings.observer == Observer.FIRST_ORDER,
                                      settings.observer == Observer.SUPER_TWISTING_KNOWN_INPUT)
        return SlidingModeState(1.0, x, f, x, select(uses_known_input, f, s.z), s.sliding, s.unknown_part,
                                s.h_last, s.switching, s.switching_filtered, s.z)

    def advanced():
        unknown = tuple(map(sub, s.derivative, f))

        def lead():
            # On the sliding surface the implicit estimate of the unknown part is its mean
            # over the step, i.e. its value h/2 ago: extrapolate linearly to this sample
            # from the previous step's mean (centres (h + h_last)/2 apart).
            gain = h / (h + s.h_last)
            return tuple([fk + u + (u - u_prev) * gain for fk, u, u_prev in zip(f, unknown, s.unknown_part)])

        leads = logical_and(logical_and(settings.lead_compensation,
                                        settings.discretisation == Discretisation.IMPLICIT), s.h_last > 0.0)
        return SlidingModeState(s.initialised, x, f, s.x_hat, branch(leads, lead, lambda: s.derivative), s.sliding,
                                unknown, h, s.switching, s.switching_filtered, s.z)

    def repeated():
        return SlidingModeState(s.initialised, x, f, s.x_hat, s.derivative, s.sliding, s.unknown_part, s.h_last,
                                s.switching, s.switching_filtered, s.z)

    return branch(s.initialised != 0.0, lambda: branch(h > 0.0, advanced, repeated), first_sample)


def sliding_mode_step(state: SlidingModeState, h: float, x: tuple, f: tuple, settings) -> SlidingModeState:
    """Take the sample `x` [rad/s] measured h [s] after the previous one, with the known part `f`
    [rad/s2] of dx/dt (section 4.1; (0, 0, 0) for the pure differentiator); the estimate of dx/dt is
    the new state's `derivative`. The first sample initialises x_hat on x. On floats only (the loop
    over the sub-steps; the generated C loops over `sliding_mode_substep` itself)."""
    for j in range(int(sliding_mode_substeps(state, h, settings))):
        state = sliding_mode_substep(state, j, h, x, f, settings)
    return sliding_mode_finish(state, h, x, f, settings)


def is_held_frame(value: float, last_measurement: float, held_time: float, hold_max: float) -> bool:
    """Section 4.5: `value` repeats the last new measurement, `held_time` [s] after it, within
    `hold_max` [s]: a held CAN frame, not a measurement. `HOLD_TOLERANCE` keeps a step size that
    divides hold_max (10 steps of 10 ms against 0.1 s) from counting one way or the other with the
    round-off of the summed steps."""
    return logical_and(value == last_measurement, held_time <= hold_max + HOLD_TOLERANCE)


def is_outlier(innovation: float, limit: float, after_outlier: bool) -> bool:
    """Section 5.6: a new value further than `limit` from its prediction is an outlier, unless the
    previous new value was one too: two in a row are a real change."""
    return logical_and(logical_not(after_outlier), abs(innovation) > limit)


class KalmanDifferentiatorState(NamedTuple):
    """What a three-state Kalman filter with held-frame detection keeps (`kalman_differentiator_step`,
    section 4.5's reference; the yaw filter of section 4.6 extends it; the spring tracking's filters
    of section 5.7 carry its model in their states); the default is the state before the first sample."""

    initialised: Annotated[float, "-"] = 0.0          # 1.0 once the first sample was taken
    x: Annotated[tuple, "x, x/s, x/s2"] = (0.0, 0.0, 0.0)  # the states (x, dx/dt, d2x/dt2), unit x of the measurement
    P: Annotated[tuple, "covariance"] = (0.0,) * 6    # upper entries p00, p01, p02, p11, p12, p22
    last_measurement: Annotated[float, "x"] = 0.0     # last new value
    held_time: Annotated[float, "s"] = 0.0            # since the last new value
    after_outlier: Annotated[float, "-"] = 0.0        # 1.0: the last new value was an outlier


# F = [[1, h, h^2/2], [0, 1, h], [0, 0, 1]]; the measurement z = x + noise
_CONSTANT_JERK = TransitionShape(3, {0: (0, 1, 2), 1: (1, 2)}, ones=((0, 0), (1, 1)), noise=(0, 1, 2, 3, 4, 5))
_VALUE = Measurement(3, (0,), ones=(0,))


def kalman_differentiator_step(k: KalmanDifferentiatorState, h: float, z: float, q: float, noise: float,
                               hold_max: float, outlier_limit: float = math.inf,
                               initial_variances: tuple[float, float] = (INITIAL_DERIVATIVE_VARIANCE,
                                                                         INITIAL_RATE_VARIANCE)):
    """Kalman differentiator of one measured velocity x, section 4.5: the sample z measured h [s]
    after the previous one. Returns the next state and its estimate of dx/dt.

    Model: d3x/dt3 white with intensity `q` [(unit of x)^2 / s^5]; states (x, dx/dt, d2x/dt2),
    measurement x with noise of standard deviation `noise` [unit of x]. Predict over the step h
    with F = [[1, h, h^2/2], [0, 1, h], [0, 0, 1]] and the exact discrete process noise
    q [[h^5/20, h^4/8, h^3/6], [h^4/8, h^3/3, h^2/2], [h^3/6, h^2/2, h]]; then update with the
    sample, unless it repeats the last measured value within `hold_max` [s] of the last new one
    (a held CAN frame is not a new sample); with a finite `outlier_limit` [unit of x], a new value
    further than that from its prediction is an outlier and only predicted over, unless the
    previous new value was one too (`is_outlier`, section 5.6). The estimate of dx/dt is the second state after the
    update: the gains follow from q, the noise and each step's h through the Riccati recursion.
    P is held as its six upper entries (p00, p01, p02, p11, p12, p22). `initial_variances`: p11 and
    p22 at the first sample [(unit/s)^2, (unit/s^2)^2]. Scalar arithmetic; the native FMU's C is
    generated from it.
    """
    r = noise * noise

    def started():
        return k._replace(initialised=1.0, x=(z, 0.0, 0.0),
                          P=(r, 0.0, 0.0, initial_variances[0], 0.0, initial_variances[1]),
                          last_measurement=z, held_time=0.0), 0.0

    def stepped():
        a, b = h, 0.5 * h * h
        h2 = h * h
        h3 = h2 * h
        # predict: x = F x, P = F P F^T + q Q(h)
        Q = (q * (h3 * h2 / 20.0), q * (h2 * h2 / 8.0), q * (h3 / 6.0), q * (h3 / 3.0), q * (h2 / 2.0), q * h)
        x, P = kalman_predict(k.x, k.P, _CONSTANT_JERK, ((ONE, a, b), (ONE, a)), Q)
        held_time = k.held_time + h
        predicted = KalmanDifferentiatorState(1.0, x, P, k.last_measurement, held_time, k.after_outlier)

        def new_value():
            # update with the scalar measurement z of x
            PH, s, innovation = kalman_innovation(x, P, _VALUE, (ONE,), z, r)
            outlier = is_outlier(innovation, outlier_limit, k.after_outlier != 0.0)

            def updated():
                return kalman_scalar_update(x, P, PH, s, innovation)

            x_new, P_new = branch(outlier, lambda: (x, P), updated)
            return KalmanDifferentiatorState(1.0, x_new, P_new, z, 0.0, flag(outlier))

        state = branch(is_held_frame(z, k.last_measurement, held_time, hold_max), lambda: predicted, new_value)
        return state, state.x[1]

    return branch(k.initialised != 0.0, lambda: branch(h > 0.0, stepped, lambda: (k, k.x[1])), started)
