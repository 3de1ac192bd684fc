"""The lateral forces follow their load, docs/method.md section 5.8. No FMI.

The lateral balance (section 5.2) gives each axle's lateral force at every sample from `a_y` and
the yaw acceleration, with their noise: 0.02 m/s2 on `a_y` is 200 N on a 10 t truck, white up
to the 50 Hz of a 10 ms step. The force itself is a tyre's: `F_y = mu F_z`, the axle load `F_z`
times a force-to-load ratio `mu` that the slip angle sets through the tyre's relaxation (a lag
of sigma_y / v, some 30-50 ms), so that `mu` is smooth while on a rough road `F_z`, and `F_y`
with it, swings at the wheel hop's 8-15 Hz. `LateralForceFilter` is a Kalman filter of `mu` on a
constant-rate model measured by the balance's force through the axle's dynamic load:

    x = (mu, dmu/dt),  d2mu/dt2 white of intensity q [1/s3],  z = F_z mu + noise (R [N2]),

so that its output `F_z mu` keeps the load's swing, which the load estimate of section 5.1 gives
at every sample, and drops what is fast in the balance but not in the ratio (the noise of `a_y`,
the error of the roll acceleration). Scalar arithmetic in the order the C port repeats
(estimator_core.c lateral_filter_step).
"""

from __future__ import annotations

import operator

START_RATE_DEVIATION = 1.0  # 1/s, 1 sigma of dmu/dt at the first sample (5.8)


class LateralForceFilter:
    """Kalman filter of one axle's force-to-load ratio mu = F_y / F_z [-] and its rate [1/s] (section 5.8).

    P is held as its 3 upper entries (P00, P01, P11)."""

    _STATE = ("initialised", "ratio", "rate", "P")
    _state_getter = operator.attrgetter(*_STATE)  # get_state runs at every sample: one C-level call (of _STATE)

    def __init__(self, q: float) -> None:
        """q [1/s3]: intensity of the white d2mu/dt2."""
        self.q = q
        self.reset()

    def reset(self) -> None:
        self.initialised, self.ratio, self.rate, self.P = False, 0.0, 0.0, (0.0, 0.0, 0.0)

    def get_state(self) -> tuple:
        return self._state_getter(self)

    def set_state(self, state: tuple) -> None:
        for name, value in zip(self._STATE, state):
            setattr(self, name, value)

    def predict(self, h: float) -> None:
        """Advance the ratio over h [s] without a measurement (the balance not computed: section 5.4)."""
        if not self.initialised or not h > 0.0:
            return
        p00, p01, p11 = self.P
        q = self.q
        h2 = h * h
        self.ratio = self.ratio + h * self.rate
        self.P = (((p00 + (2.0 * h) * p01) + h2 * p11) + q * (h2 * h / 3.0), (p01 + h * p11) + q * (h2 / 2.0),
                  p11 + q * h)

    def step(self, h: float, force: float, load: float, noise: float) -> float:
        """The balance's lateral force `force` [N] of this sample, h [s] after the previous one, at the axle
        load `load` [N] (> 0, `wheel_filter_load`), with its noise [N, 1 sigma]; returns load times the
        filtered ratio [N]."""
        r = noise * noise
        if not self.initialised:
            self.initialised = True
            self.ratio, self.rate = force / load, 0.0
            self.P = (r / (load * load), 0.0, START_RATE_DEVIATION * START_RATE_DEVIATION)
            return force
        if h > 0.0:
            self.predict(h)
            p00, p01, p11 = self.P
            # update with z = load mu: n = P H^T, s = H P H^T + noise^2, gains k = n / s
            n0, n1 = load * p00, load * p01
            s = load * n0 + r
            inverse = 1.0 / s
            k0, k1 = n0 * inverse, n1 * inverse
            innovation = force - load * self.ratio
            self.ratio, self.rate = self.ratio + k0 * innovation, self.rate + k1 * innovation
            self.P = (p00 - k0 * n0, p01 - k0 * n1, p11 - k1 * n1)
        return load * self.ratio
