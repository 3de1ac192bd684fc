"""The lateral forces follow their load, docs/method.md section 5.8. No FMI.

The lateral balance (section 5.2) gives each axle's lateral force at every sample from `a_y` and
the yaw acceleration, with their noise: 0.02 m/s2 on `a_y` is 200 N on a 10 t truck, white up
to the 50 Hz of a 10 ms step. The force itself is a tyre's: `F_y = mu F_z`, the axle load `F_z`
times a force-to-load ratio `mu` that the slip angle sets through the tyre's relaxation (a lag
of sigma_y / v, some 30-50 ms), so that `mu` is smooth while on a rough road `F_z`, and `F_y`
with it, swings at the wheel hop's 8-15 Hz. `lateral_filter_step` is a Kalman filter of `mu` on a
constant-rate model measured by the balance's force through the axle's dynamic load:

    x = (mu, dmu/dt),  d2mu/dt2 white of intensity q [1/s3],  z = F_z mu + noise (R [N2]),

so that its output `F_z mu` keeps the load's swing, which the load estimate of section 5.1 gives
at every sample, and drops what is fast in the balance but not in the ratio (the noise of `a_y`,
the error of the roll acceleration). Scalar arithmetic, plain floats in the Python FMU; the native FMU's C is generated from it.
"""

from __future__ import annotations

from typing import Annotated, NamedTuple

from truck_contract.algebra import branch

from .kalman import (ONE, Measurement, TransitionShape, fit_scale, innovation_fit, kalman_innovation, kalman_predict,
                     kalman_scalar_update)
from .tuning import BALANCE_FIT_WINDOW, START_RATE_DEVIATION


class LateralFilterState(NamedTuple):
    """One axle's force-to-load ratio mu = F_y / F_z and its rate (section 5.8); the default is the
    state before the first sample."""

    initialised: Annotated[float, "-"] = 0.0  # 1.0 once the first sample was taken
    ratio: Annotated[float, "-"] = 0.0        # mu
    rate: Annotated[float, "1/s"] = 0.0       # dmu/dt
    P: Annotated[tuple, "1, 1/s, 1/s2"] = (0.0, 0.0, 0.0)  # covariance, upper entries (P00, P01, P11)
    balance_fit: Annotated[float, "-"] = 1.0  # mean normalised innovation squared over BALANCE_FIT_WINDOW


_TRANSITION = TransitionShape(2, {0: (0, 1)}, ones=((0, 0),), noise=(0, 1, 2))  # F = [[1, h], [0, 1]], Q full
_FORCE = Measurement(2, (0,))  # z = F_z mu + noise


def lateral_filter_predict(k: LateralFilterState, h: float, q: float) -> LateralFilterState:
    """Advance the ratio over h [s] without a measurement (the balance not computed: section 5.4); q [1/s3]
    is the intensity of the white d2mu/dt2: x = F x, P = F P F^T + Q, F = [[1, h], [0, 1]],
    Q = q [[h^3/3, h^2/2], [h^2/2, h]]."""
    def predicted():
        h2 = h * h
        (ratio, rate), P = kalman_predict((k.ratio, k.rate), k.P, _TRANSITION, ((ONE, h),),
                                          (q * (h2 * h / 3.0), q * (h2 / 2.0), q * h))
        return LateralFilterState(1.0, ratio, rate, P, k.balance_fit)
    return branch(k.initialised != 0.0, lambda: branch(h > 0.0, predicted, lambda: k), lambda: k)


def lateral_filter_step(k: LateralFilterState, h: float, force: float, load: float, noise: float,
                        q: float) -> tuple[LateralFilterState, float]:
    """The balance's lateral force `force` [N] of this sample, h [s] after the previous one, at the axle
    load `load` [N] (> 0, `wheel_filter_load`), with its noise [N, 1 sigma]; q [1/s3] as in
    `lateral_filter_predict`. Returns the next state and load times the filtered ratio [N].

    The filter checks the balance on its own innovations (section 5.8): the mean of their normalised square
    over BALANCE_FIT_WINDOW, where it is over 1, is how much noisier the balance is than `noise` says, and the
    measurement's noise variance is taken that much larger."""
    r = noise * noise

    def started():
        return LateralFilterState(1.0, force / load, 0.0,
                                  (r / (load * load), 0.0, START_RATE_DEVIATION * START_RATE_DEVIATION), 1.0), force

    def updated():
        p = lateral_filter_predict(k, h, q)
        # the measurement z = load mu + noise, its noise variance as the balance's innovations show it
        inflated = r * fit_scale(k.balance_fit)  # N2
        PH, variance, innovation = kalman_innovation((p.ratio, p.rate), p.P, _FORCE, (load,), force, inflated)
        (ratio, rate), P = kalman_scalar_update((p.ratio, p.rate), p.P, PH, variance, innovation)
        # the check, on the innovation's variance at the noise as set
        fit = innovation_fit(k.balance_fit, innovation, (variance - inflated) + r, h, BALANCE_FIT_WINDOW)
        return LateralFilterState(1.0, ratio, rate, P, fit), load * ratio

    return branch(k.initialised != 0.0, lambda: branch(h > 0.0, updated, lambda: (k, load * k.ratio)), started)
