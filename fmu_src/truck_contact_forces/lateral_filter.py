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

START_RATE_DEVIATION = 1.0  # 1/s, 1 sigma of dmu/dt at the first sample (5.8)


class LateralFilterState(NamedTuple):
    """One axle's force-to-load ratio mu = F_y / F_z and its rate (section 5.8); the default is the
    state before the first sample."""

    initialised: Annotated[float, "-"] = 0.0  # 1.0 once the first sample was taken
    ratio: Annotated[float, "-"] = 0.0        # mu
    rate: Annotated[float, "1/s"] = 0.0       # dmu/dt
    P: Annotated[tuple, "1, 1/s, 1/s2"] = (0.0, 0.0, 0.0)  # covariance, upper entries (P00, P01, P11)


def lateral_filter_predict(k: LateralFilterState, h: float, q: float) -> LateralFilterState:
    """Advance the ratio over h [s] without a measurement (the balance not computed: section 5.4); q [1/s3]
    is the intensity of the white d2mu/dt2."""
    def predicted():
        p00, p01, p11 = k.P
        h2 = h * h
        return LateralFilterState(1.0, k.ratio + h * k.rate, k.rate,
                                  (((p00 + (2.0 * h) * p01) + h2 * p11) + q * (h2 * h / 3.0),
                                   (p01 + h * p11) + q * (h2 / 2.0), p11 + q * h))
    return branch(k.initialised != 0.0, lambda: branch(h > 0.0, predicted, lambda: k), lambda: k)


def lateral_filter_step(k: LateralFilterState, h: float, force: float, load: float, noise: float,
                        q: float) -> tuple[LateralFilterState, float]:
    """The balance's lateral force `force` [N] of this sample, h [s] after the previous one, at the axle
    load `load` [N] (> 0, `wheel_filter_load`), with its noise [N, 1 sigma]; q [1/s3] as in
    `lateral_filter_predict`. Returns the next state and load times the filtered ratio [N]."""
    r = noise * noise

    def started():
        return LateralFilterState(1.0, force / load, 0.0,
                                  (r / (load * load), 0.0, START_RATE_DEVIATION * START_RATE_DEVIATION)), force

    def updated():
        p = lateral_filter_predict(k, h, q)
        p00, p01, p11 = p.P
        # update with z = load mu: n = P H^T, s = H P H^T + noise^2, gains k = n / s
        n0, n1 = load * p00, load * p01
        s = load * n0 + r
        inverse = 1.0 / s
        k0, k1 = n0 * inverse, n1 * inverse
        innovation = force - load * p.ratio
        ratio = p.ratio + k0 * innovation
        return LateralFilterState(1.0, ratio, p.rate + k1 * innovation,
                                  (p00 - k0 * n0, p01 - k0 * n1, p11 - k1 * n1)), load * ratio

    return branch(k.initialised != 0.0, lambda: branch(h > 0.0, updated, lambda: (k, load * k.ratio)), started)
