"""Sliding-mode observers of the derivatives of the measured velocities (docs/method.md section 4).

Each observer differentiates a vector of measured velocities, one channel per component
with diagonal gains, from samples taken at the communication points. Two observers:

- `FirstOrderSlidingModeObserver`, section 4.1 (paper section III.A, eq. (12)):
  dx_hat/dt = f_known + K sign(e), e = x - x_hat; derivative estimate f_known + K sign(e),
  optionally with the switching term low-pass filtered (equivalent output injection, tau_eq).
- `SuperTwistingDifferentiator`, section 4.2 (paper section III.B, eq. (15)):
  dx_hat/dt = [f_known +] z + lambda |e|^(1/2) sign(e), dz/dt = alpha sign(e); estimate
  [f_known +] z. Without the known input it is Levant's robust exact differentiator as in the
  paper; with it (`use_known_input=True`) it is the super-twisting observer of section 4.2.

Beside them, section 4.5: `KalmanDifferentiator`, a linear Kalman filter on one channel with a
constant-jerk model, whose gains follow from the noise level, the model's intensity and the
actual step. Observer 4, a Kalman filter on the yaw rate that adds the single-track model
(section 4.6) and on the wheel speeds the wheel and tyre filters of section 4.7 (or this module's
super-twisting differentiator), is `yaw_model.KalmanYawObserver`.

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
taken at its start in the explicit one. State is held in tuples of floats, one entry per
channel, that each step replaces, so `get_state()` is a cheap snapshot and `set_state()` a
rollback. The channels are few (three) and stepped at every communication point inside an
FMU, so the arithmetic is scalar (`math`), which costs a fraction of numpy's per-call
overhead on 3-element arrays; per channel it goes through `map` and comprehensions over
`zip`, cheaper than indexing and appending in a loop (same operations in the same order, so
the same bits).
"""

from __future__ import annotations

import math
import operator
from typing import Sequence

def _sign(v: float) -> float:
    return 1.0 if v > 0.0 else -1.0 if v < 0.0 else 0.0


def implicit_first_order_step(h: float, x_hat: float, x_new: float, f_mean: float, K: float):
    """Backward Euler of dx_hat/dt = f + K sign(x - x_hat) over h, closed form.

    Returns (x_hat_new, sign_value, sliding): sign_value in [-1, 1] is the selected element
    of Sgn(e_new); on the surface (|w| <= h K) e_new = 0 and sign_value = w / (h K).
    """
    w = x_new - x_hat - h * f_mean
    threshold = h * K
    if abs(w) <= threshold:
        return x_new, w / threshold, True
    sign_w = _sign(w)
    return x_new - (w - threshold * sign_w), sign_w, False


def implicit_super_twisting_step(h: float, x_hat: float, z: float, x_new: float, f_mean: float,
                                 alpha: float, lam: float):
    """Backward Euler of the super-twisting equations over h, closed form (section 4.2, 4.3).

    Solves e + h lambda |e|^(1/2) s + h^2 alpha s = w, s in Sgn(e), with
    w = x_new - x_hat - h (f_mean + z). Returns (x_hat_new, z_new, sliding).
    """
    w = x_new - x_hat - h * (f_mean + z)
    threshold = h * h * alpha
    if abs(w) <= threshold:
        return x_new, z + w / h, True           # e = 0, s = w / (h^2 alpha)
    sign_w = _sign(w)
    hl = h * lam
    root = 0.5 * (math.sqrt(hl * hl + 4.0 * (abs(w) - threshold)) - hl)  # sqrt|e|
    return x_new - sign_w * root * root, z + h * alpha * sign_w, False


class _SlidingModeObserver:
    """Common step logic: initialisation, sub-steps, lead, state snapshot. Not used directly."""

    def __init__(self, n_channels: int, implicit: bool = True, n_substeps: int = 1,
                 lead_compensation: bool = True) -> None:
        if n_substeps < 1:
            raise ValueError(f"n_substeps = {n_substeps} must be >= 1")
        self.n_channels = n_channels
        self.implicit = implicit
        self.n_substeps = int(n_substeps)
        self.lead_compensation = lead_compensation
        self.reset()

    def reset(self) -> None:
        """Forget all samples; the next `step` initialises the observer on its measurement."""
        zeros = (0.0,) * self.n_channels
        self.initialised = False
        self.x_last = zeros          # last measurement [unit of x]
        self.f_last = zeros          # known input at the last sample [unit of x / s]
        self.x_hat = zeros           # estimate of x [unit of x]
        self.derivative = zeros      # estimate of dx/dt [unit of x / s]
        self.sliding = (False,) * self.n_channels  # on the sliding surface after the last step
        self.unknown_part = zeros    # derivative - f_known, before the lead [unit of x / s]
        self.h_last = 0.0            # length of the last step [s]
        self._reset_internal()

    def step(self, h: float, x: Sequence[float], f_known: Sequence[float] | None = None) -> tuple:
        """Take the sample `x` measured `h` seconds after the previous one; return dx/dt estimate.

        `f_known` is the known part of dx/dt at this sample (section 4.1; ignored by the pure
        differentiator). The first call initialises x_hat on x and returns f_known (or 0).
        """
        x = tuple(map(float, x))
        f = (0.0,) * self.n_channels if f_known is None else tuple(map(float, f_known))
        if not self.initialised:
            self.initialised = True
            self.x_hat = x
            self._initialise(f)
        elif h > 0.0:
            n = self.n_substeps
            if n == 1:
                self._substep(h, self.x_last, x, self.f_last, f)
            else:
                x0, f0 = self.x_last, self.f_last
                for j in range(n):
                    a, b = j / n, (j + 1) / n
                    self._substep(h / n, _lerp(x0, x, a), _lerp(x0, x, b), _lerp(f0, f, a), _lerp(f0, f, b))
            unknown = tuple(map(operator.sub, self.derivative, f))
            if self.lead_compensation and self.implicit and self.h_last > 0.0:
                # On the sliding surface the implicit estimate of the unknown part is its mean
                # over the step, i.e. its value h/2 ago: extrapolate linearly to this sample
                # from the previous step's mean (centres (h + h_last)/2 apart).
                gain = h / (h + self.h_last)
                self.derivative = tuple([fk + u + (u - u_prev) * gain
                                         for fk, u, u_prev in zip(f, unknown, self.unknown_part)])
            self.unknown_part = unknown
            self.h_last = h
        self.x_last = x
        self.f_last = f
        return self.derivative

    _STATE = ("initialised", "x_last", "f_last", "x_hat", "derivative", "sliding", "unknown_part", "h_last")

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        # get_state runs at every sample (the estimator's rollback point): one C-level call
        # instead of a generator of getattr. A class attribute, so deepcopy and pickle of an
        # observer never see it.
        cls._state_getter = operator.attrgetter(*(cls._STATE + cls._INTERNAL))

    def get_state(self) -> tuple:
        """Snapshot of the whole observer state (immutable values, never mutated in place)."""
        return self._state_getter(self)

    def set_state(self, state: tuple) -> None:
        """Restore a snapshot taken by `get_state`."""
        for name, value in zip(self._STATE + self._INTERNAL, state):
            setattr(self, name, value)

    # Subclass interface
    _INTERNAL: tuple[str, ...] = ()

    def _reset_internal(self) -> None:
        raise NotImplementedError

    def _initialise(self, f: tuple) -> None:
        raise NotImplementedError

    def _substep(self, h: float, x_a: tuple, x_b: tuple, f_a: tuple, f_b: tuple) -> None:
        raise NotImplementedError


def _lerp(a: tuple, b: tuple, s: float) -> tuple:
    return tuple(ai + s * (bi - ai) for ai, bi in zip(a, b))


def _positive_gains(name: str, values) -> tuple[float, ...]:
    gains = tuple(float(v) for v in values)
    if not gains or not all(math.isfinite(g) and g > 0.0 for g in gains):
        raise ValueError(f"{name} = {list(gains)} must be finite and > 0")
    return gains


class FirstOrderSlidingModeObserver(_SlidingModeObserver):
    """First-order sliding-mode observer, section 4.1 (paper eq. (12), gain condition (14)).

    Parameters: `K` gains per channel [unit of x / s], larger than the bound of the unknown
    part of dx/dt; `tau_eq` [s] time constant of the equivalent-injection filter on the
    switching term (0: the raw switching term, as in the paper's figures 4-9).
    """

    _INTERNAL = ("switching", "switching_filtered")

    def __init__(self, K, tau_eq: float = 0.0, implicit: bool = True, n_substeps: int = 1,
                 lead_compensation: bool = True) -> None:
        self.K = _positive_gains("first-order gains K", K)
        if not (math.isfinite(tau_eq) and tau_eq >= 0.0):
            raise ValueError(f"tau_eq = {tau_eq} s must be finite and >= 0")
        self.tau_eq = float(tau_eq)
        super().__init__(len(self.K), implicit, n_substeps, lead_compensation)

    def _reset_internal(self) -> None:
        self.switching = (0.0,) * self.n_channels           # K sign(e) [unit of x / s]
        self.switching_filtered = (0.0,) * self.n_channels  # after the tau_eq filter

    def _initialise(self, f: tuple) -> None:
        self.derivative = f

    def _substep(self, h, x_a, x_b, f_a, f_b) -> None:
        x_hat, switching, sliding = [], [], []
        for i, K in enumerate(self.K):
            if self.implicit:
                xh, sign_value, on_surface = implicit_first_order_step(h, self.x_hat[i], x_b[i],
                                                                       0.5 * (f_a[i] + f_b[i]), K)
            else:
                xh = self.x_hat[i] + h * (f_a[i] + K * _sign(x_a[i] - self.x_hat[i]))
                e = x_b[i] - xh
                sign_value = _sign(e)
                on_surface = abs(e) <= h * K  # explicit switching never rests on the surface: within one step's band
            x_hat.append(xh)
            switching.append(K * sign_value)
            sliding.append(on_surface)
        self.x_hat, self.switching, self.sliding = tuple(x_hat), tuple(switching), tuple(sliding)
        if self.tau_eq > 0.0:
            decay = math.exp(-h / self.tau_eq)  # exact discretisation of the first-order lag
            self.switching_filtered = tuple(decay * v_f + (1.0 - decay) * v
                                            for v_f, v in zip(self.switching_filtered, self.switching))
        else:
            self.switching_filtered = self.switching
        self.derivative = tuple(f + v for f, v in zip(f_b, self.switching_filtered))


class SuperTwistingDifferentiator(_SlidingModeObserver):
    """Super-twisting robust exact differentiator / observer, section 4.2 (paper eq. (15)).

    Parameters per channel: `alpha` [unit of x / s^2], `lambda_` [(unit of x)^(1/2) / s].
    Levant's sufficient condition for |d2x/dt2| <= L: alpha > L and
    lambda^2 >= 4 L (alpha + L) / (alpha - L) (`parameters.levant_bound`).
    `use_known_input`: add f_known to dx_hat/dt so that z estimates only the unknown part.
    """

    _INTERNAL = ("z",)

    def __init__(self, alpha, lambda_, use_known_input: bool = False, implicit: bool = True,
                 n_substeps: int = 1, lead_compensation: bool = True) -> None:
        self.alpha = _positive_gains("super-twisting gains alpha", alpha)
        self.lambda_ = _positive_gains("super-twisting gains lambda", lambda_)
        if len(self.alpha) != len(self.lambda_):
            raise ValueError("alpha and lambda must have one value per channel")
        self.use_known_input = use_known_input
        super().__init__(len(self.alpha), implicit, n_substeps, lead_compensation)

    def _reset_internal(self) -> None:
        self.z = (0.0,) * self.n_channels  # estimate of dx/dt, or of its unknown part [unit of x / s]

    def _initialise(self, f: tuple) -> None:
        self.derivative = f if self.use_known_input else self.z

    def _substep(self, h, x_a, x_b, f_a, f_b) -> None:
        known = self.use_known_input
        x_hat, z, sliding, derivative = [], [], [], []
        for i, (alpha, lam) in enumerate(zip(self.alpha, self.lambda_)):
            if self.implicit:
                f_mean = 0.5 * (f_a[i] + f_b[i]) if known else 0.0
                xh, zi, on_surface = implicit_super_twisting_step(h, self.x_hat[i], self.z[i], x_b[i], f_mean,
                                                                  alpha, lam)
            else:
                e = x_a[i] - self.x_hat[i]
                sign_e = _sign(e)
                f_start = f_a[i] if known else 0.0
                xh = self.x_hat[i] + h * (f_start + self.z[i] + lam * math.sqrt(abs(e)) * sign_e)
                zi = self.z[i] + h * alpha * sign_e
                on_surface = abs(x_b[i] - xh) <= h * h * alpha
            x_hat.append(xh)
            z.append(zi)
            sliding.append(on_surface)
            derivative.append((f_b[i] if known else 0.0) + zi)
        self.x_hat, self.z, self.sliding, self.derivative = tuple(x_hat), tuple(z), tuple(sliding), tuple(derivative)


HOLD_TOLERANCE = 1e-9  # s: a value repeated for hold_max and up to this longer is still a held frame


def is_held_frame(value: float, last_measurement: float, held_time: float, hold_max: float) -> bool:
    """Section 4.5: `value` repeats the last new measurement, `held_time` [s] after it, within
    `hold_max` [s]: a held CAN frame, not a measurement. `HOLD_TOLERANCE` keeps a step size that
    divides hold_max (10 steps of 10 ms against 0.1 s) from counting one way or the other with the
    round-off of the summed steps."""
    return value == last_measurement and held_time <= hold_max + HOLD_TOLERANCE


def is_outlier(innovation: float, limit: float, after_outlier: bool) -> bool:
    """Section 5.6: a new value further than `limit` from its prediction is an outlier, unless the
    previous new value was one too: two in a row are a real change."""
    return not after_outlier and abs(innovation) > limit


class ThreeStateFilter:
    """What a three-state Kalman filter with held-frame detection keeps: its states `x`, the six upper
    entries of P, the last new measurement, the time since it and whether it was an outlier.
    `KalmanDifferentiator`, section 4.5's reference (the yaw filter of section 4.6 extends it; the
    spring tracking's filters of section 5.7 carry its model in their states; no C port of its own)."""

    _STATE = ("initialised", "x", "P", "last_measurement", "held_time", "after_outlier")

    def reset(self) -> None:
        self.initialised = False
        self.x = (0.0, 0.0, 0.0)     # the states, in the subclass's units
        self.P = (0.0,) * 6          # covariance, upper entries p00, p01, p02, p11, p12, p22
        self.last_measurement = 0.0  # last new value [unit of the measurement]
        self.held_time = 0.0         # s since the last new value
        self.after_outlier = False   # the last new value was an outlier

    def get_state(self) -> tuple:
        return tuple(getattr(self, name) for name in self._STATE)

    def set_state(self, state: tuple) -> None:
        for name, value in zip(self._STATE, state):
            setattr(self, name, value)


class KalmanDifferentiator(ThreeStateFilter):
    """Kalman differentiator of one measured velocity x, section 4.5.

    Model: d3x/dt3 white with intensity `q` [(unit of x)^2 / s^5]; states (x, dx/dt, d2x/dt2),
    measurement x with noise of standard deviation `noise` [unit of x]. Predict over the step h
    with F = [[1, h, h^2/2], [0, 1, h], [0, 0, 1]] and the exact discrete process noise
    q [[h^5/20, h^4/8, h^3/6], [h^4/8, h^3/3, h^2/2], [h^3/6, h^2/2, h]]; then update with the
    sample, unless it repeats the last measured value within `hold_max` [s] of the last new one
    (a held CAN frame is not a new sample); with a finite `outlier_limit` [unit of x], a new value
    further than that from its prediction is an outlier and only predicted over, unless the
    previous new value was one too (`is_outlier`, section 5.6). The estimate of dx/dt is the second state after the
    update: the gains follow from q, the noise and each step's h through the Riccati recursion.
    P is held as its six upper entries (p00, p01, p02, p11, p12, p22). Scalar arithmetic, in the
    order the C port repeats.
    """

    INITIAL_DERIVATIVE_VARIANCE = 1.0  # (unit of x / s)^2, p11 at the first sample
    INITIAL_RATE_VARIANCE = 10.0       # (unit of x / s^2)^2, p22 at the first sample

    def __init__(self, q: float, noise: float, hold_max: float, outlier_limit: float = math.inf,
                 initial_variances: tuple[float, float] | None = None) -> None:
        """`initial_variances`: p11 and p22 at the first sample [(unit/s)^2, (unit/s^2)^2]; by default
        INITIAL_DERIVATIVE_VARIANCE and INITIAL_RATE_VARIANCE."""
        if not (math.isfinite(q) and q > 0.0 and math.isfinite(noise) and noise > 0.0 and hold_max >= 0.0
                and outlier_limit > 0.0):
            raise ValueError(f"Kalman differentiator: q = {q}, noise = {noise} and outlier_limit = {outlier_limit} "
                             f"must be > 0, hold_max = {hold_max} s >= 0")
        self.q, self.noise, self.hold_max = float(q), float(noise), float(hold_max)
        self.outlier_limit = float(outlier_limit)
        self.initial_variances = initial_variances or (self.INITIAL_DERIVATIVE_VARIANCE, self.INITIAL_RATE_VARIANCE)
        self.reset()

    def step(self, h: float, z: float) -> float:
        """Take the sample z measured h [s] after the previous one; return the estimate of dx/dt."""
        r = self.noise * self.noise
        if not self.initialised:
            self.initialised = True
            self.x = (z, 0.0, 0.0)
            self.P = (r, 0.0, 0.0, self.initial_variances[0], 0.0, self.initial_variances[1])
            self.last_measurement, self.held_time = z, 0.0
            return self.x[1]
        if not h > 0.0:
            return self.x[1]
        x0, x1, x2 = self.x
        p00, p01, p02, p11, p12, p22 = self.P
        a, b = h, 0.5 * h * h
        # predict: x = F x, P = F P F^T + q Q(h), with M = F P
        x0, x1 = x0 + a * x1 + b * x2, x1 + a * x2
        m00, m01, m02 = p00 + a * p01 + b * p02, p01 + a * p11 + b * p12, p02 + a * p12 + b * p22
        m11, m12 = p11 + a * p12, p12 + a * p22
        h2 = h * h
        h3 = h2 * h
        q = self.q
        p00 = m00 + a * m01 + b * m02 + q * (h3 * h2 / 20.0)
        p01 = m01 + a * m02 + q * (h2 * h2 / 8.0)
        p02 = m02 + q * (h3 / 6.0)
        p11 = m11 + a * m12 + q * (h3 / 3.0)
        p12 = m12 + q * (h2 / 2.0)
        p22 = p22 + q * h
        self.held_time += h
        if not is_held_frame(z, self.last_measurement, self.held_time, self.hold_max):
            # update with the scalar measurement z of x
            s = p00 + r
            innovation = z - x0
            outlier = is_outlier(innovation, self.outlier_limit, self.after_outlier)
            if not outlier:
                k0, k1, k2 = p00 / s, p01 / s, p02 / s
                x0, x1, x2 = x0 + k0 * innovation, x1 + k1 * innovation, x2 + k2 * innovation
                p11, p12, p22 = p11 - k1 * p01, p12 - k1 * p02, p22 - k2 * p02
                p00, p01, p02 = p00 - k0 * p00, p01 - k0 * p01, p02 - k0 * p02
            self.last_measurement, self.held_time, self.after_outlier = z, 0.0, outlier
        self.x = (x0, x1, x2)
        self.P = (p00, p01, p02, p11, p12, p22)
        return x1
