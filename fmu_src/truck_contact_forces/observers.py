"""Sliding-mode observers of the derivatives of the measured velocities (SPEC 4).

Each observer differentiates a vector of measured velocities, one channel per component
with diagonal gains, from samples taken at the communication points. Two observers:

- `FirstOrderSlidingModeObserver`, SPEC 4.1 (paper section III.A, eq. (12)):
  dx_hat/dt = f_known + K sign(e), e = x - x_hat; derivative estimate f_known + K sign(e),
  optionally with the switching term low-pass filtered (equivalent output injection, tau_eq).
- `SuperTwistingDifferentiator`, SPEC 4.2 (paper section III.B, eq. (15)):
  dx_hat/dt = [f_known +] z + lambda |e|^(1/2) sign(e), dz/dt = alpha sign(e); estimate
  [f_known +] z. Without the known input it is Levant's robust exact differentiator as in the
  paper; with it (`use_known_input=True`) it is the super-twisting observer of SPEC 4.2.

Discretisation (SPEC 4.3). Between two samples the measurement is interpolated linearly and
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
taken at its start in the explicit one. State is held in attributes that each step replaces
rather than mutates, so `get_state()` is a cheap snapshot and `set_state()` a rollback.
"""

from __future__ import annotations

import math

import numpy as np

IMPLICIT = 1
EXPLICIT = 2


class _SlidingModeObserver:
    """Common step logic: initialisation, sub-steps, state snapshot. Not used directly."""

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
        self.initialised = False
        self.x_last = np.zeros(self.n_channels)      # last measurement [unit of x]
        self.f_last = np.zeros(self.n_channels)      # known input at the last sample [unit of x / s]
        self.x_hat = np.zeros(self.n_channels)       # estimate of x [unit of x]
        self.derivative = np.zeros(self.n_channels)  # estimate of dx/dt [unit of x / s]
        self.sliding = np.zeros(self.n_channels, dtype=bool)  # on the sliding surface after the last step
        self.unknown_part = np.zeros(self.n_channels)  # derivative - f_known, before the lead [unit of x / s]
        self.h_last = 0.0                            # length of the last step [s]
        self._reset_internal()

    def step(self, h: float, x: np.ndarray, f_known: np.ndarray | None = None) -> np.ndarray:
        """Take the sample `x` measured `h` seconds after the previous one; return dx/dt estimate.

        `f_known` is the known part of dx/dt at this sample (SPEC 4.1; ignored by the pure
        differentiator). The first call initialises x_hat on x and returns f_known (or 0).
        """
        x = np.asarray(x, dtype=float)
        f = np.zeros(self.n_channels) if f_known is None else np.asarray(f_known, dtype=float)
        if not self.initialised:
            self.initialised = True
            self.x_hat = x
            self._initialise(f)
        elif h > 0.0:
            n = self.n_substeps
            if n == 1:
                self._substep(h, self.x_last, x, self.f_last, f)
            else:
                dh = h / n
                for j in range(n):
                    a, b = j / n, (j + 1) / n
                    self._substep(dh, self.x_last + a * (x - self.x_last), self.x_last + b * (x - self.x_last),
                                  self.f_last + a * (f - self.f_last), self.f_last + b * (f - self.f_last))
            unknown = self.derivative - f
            if self.lead_compensation and self.implicit and self.h_last > 0.0:
                # On the sliding surface the implicit estimate of the unknown part is its mean
                # over the step, i.e. its value h/2 ago: extrapolate linearly to this sample
                # from the previous step's mean (centres (h + h_last)/2 apart).
                self.derivative = f + unknown + (unknown - self.unknown_part) * (h / (h + self.h_last))
            self.unknown_part = unknown
            self.h_last = h
        self.x_last = x
        self.f_last = f
        return self.derivative

    _STATE = ("initialised", "x_last", "f_last", "x_hat", "derivative", "sliding", "unknown_part", "h_last")

    def get_state(self) -> tuple:
        """Snapshot of the whole observer state (the arrays are never mutated in place)."""
        return tuple(getattr(self, name) for name in self._STATE + self._INTERNAL)

    def set_state(self, state: tuple) -> None:
        """Restore a snapshot taken by `get_state`."""
        for name, value in zip(self._STATE + self._INTERNAL, state):
            setattr(self, name, value)

    # Subclass interface
    _INTERNAL: tuple[str, ...] = ()

    def _reset_internal(self) -> None:
        raise NotImplementedError

    def _initialise(self, f: np.ndarray) -> None:
        raise NotImplementedError

    def _substep(self, h: float, x_a: np.ndarray, x_b: np.ndarray, f_a: np.ndarray, f_b: np.ndarray) -> None:
        raise NotImplementedError


class FirstOrderSlidingModeObserver(_SlidingModeObserver):
    """First-order sliding-mode observer, SPEC 4.1 (paper eq. (12), gain condition (14)).

    Parameters: `K` gains per channel [unit of x / s], larger than the bound of the unknown
    part of dx/dt; `tau_eq` [s] time constant of the equivalent-injection filter on the
    switching term (0: the raw switching term, as in the paper's figures 4-9).
    """

    _INTERNAL = ("switching", "switching_filtered")

    def __init__(self, K, tau_eq: float = 0.0, implicit: bool = True, n_substeps: int = 1,
                 lead_compensation: bool = True) -> None:
        self.K = np.asarray(K, dtype=float)
        if np.any(~np.isfinite(self.K)) or np.any(self.K <= 0.0):
            raise ValueError(f"first-order gains K = {self.K.tolist()} must be finite and > 0")
        if not (math.isfinite(tau_eq) and tau_eq >= 0.0):
            raise ValueError(f"tau_eq = {tau_eq} s must be finite and >= 0")
        self.tau_eq = float(tau_eq)
        super().__init__(self.K.size, implicit, n_substeps, lead_compensation)

    def _reset_internal(self) -> None:
        self.switching = np.zeros(self.n_channels)           # K sign(e) [unit of x / s]
        self.switching_filtered = np.zeros(self.n_channels)  # after the tau_eq filter

    def _initialise(self, f: np.ndarray) -> None:
        self.derivative = f

    def _substep(self, h, x_a, x_b, f_a, f_b) -> None:
        K = self.K
        if self.implicit:
            w = x_b - self.x_hat - h * 0.5 * (f_a + f_b)
            threshold = h * K
            self.sliding = np.abs(w) <= threshold
            sign_value = np.where(self.sliding, w / threshold, np.sign(w))
            self.x_hat = x_b - (w - threshold * sign_value)
        else:
            self.x_hat = self.x_hat + h * (f_a + K * np.sign(x_a - self.x_hat))
            e = x_b - self.x_hat
            sign_value = np.sign(e)
            # explicit switching never rests on the surface: sliding means within one step's band
            self.sliding = np.abs(e) <= h * K
        self.switching = K * sign_value
        if self.tau_eq > 0.0:
            decay = math.exp(-h / self.tau_eq)  # exact discretisation of the first-order lag
            self.switching_filtered = decay * self.switching_filtered + (1.0 - decay) * self.switching
        else:
            self.switching_filtered = self.switching
        self.derivative = f_b + self.switching_filtered


class SuperTwistingDifferentiator(_SlidingModeObserver):
    """Super-twisting robust exact differentiator / observer, SPEC 4.2 (paper eq. (15)).

    Parameters per channel: `alpha` [unit of x / s^2], `lambda_` [(unit of x)^(1/2) / s].
    Levant's sufficient condition for |d2x/dt2| <= L: alpha > L and
    lambda^2 >= 4 L (alpha + L) / (alpha - L) (`parameters.levant_bound`).
    `use_known_input`: add f_known to dx_hat/dt so that z estimates only the unknown part.
    """

    _INTERNAL = ("z",)

    def __init__(self, alpha, lambda_, use_known_input: bool = False, implicit: bool = True,
                 n_substeps: int = 1, lead_compensation: bool = True) -> None:
        self.alpha = np.asarray(alpha, dtype=float)
        self.lambda_ = np.asarray(lambda_, dtype=float)
        for name, gain in (("alpha", self.alpha), ("lambda", self.lambda_)):
            if np.any(~np.isfinite(gain)) or np.any(gain <= 0.0):
                raise ValueError(f"super-twisting gains {name} = {gain.tolist()} must be finite and > 0")
        if self.alpha.shape != self.lambda_.shape:
            raise ValueError("alpha and lambda must have one value per channel")
        self.use_known_input = use_known_input
        super().__init__(self.alpha.size, implicit, n_substeps, lead_compensation)

    def _reset_internal(self) -> None:
        self.z = np.zeros(self.n_channels)  # estimate of dx/dt, or of its unknown part [unit of x / s]

    def _initialise(self, f: np.ndarray) -> None:
        self.derivative = f if self.use_known_input else self.z

    def _substep(self, h, x_a, x_b, f_a, f_b) -> None:
        alpha, lam = self.alpha, self.lambda_
        if self.use_known_input:
            f_mean, f_start = 0.5 * (f_a + f_b), f_a
        else:
            f_mean = f_start = f_b = 0.0
        if self.implicit:
            w = x_b - self.x_hat - h * (f_mean + self.z)
            threshold = h * h * alpha
            abs_w = np.abs(w)
            self.sliding = abs_w <= threshold
            sign_value = np.where(self.sliding, w / threshold, np.sign(w))
            # off the surface: u = sqrt|e| solves u^2 + h lambda u - (|w| - h^2 alpha) = 0
            hl = h * lam
            u = 0.5 * (np.sqrt(hl * hl + 4.0 * np.maximum(abs_w - threshold, 0.0)) - hl)
            self.z = self.z + h * alpha * sign_value
            self.x_hat = x_b - np.sign(w) * u * u
        else:
            e = x_a - self.x_hat
            sign_e = np.sign(e)
            self.x_hat = self.x_hat + h * (f_start + self.z + lam * np.sqrt(np.abs(e)) * sign_e)
            self.z = self.z + h * alpha * sign_e
            self.sliding = np.abs(x_b - self.x_hat) <= h * h * alpha
        self.derivative = f_b + self.z
