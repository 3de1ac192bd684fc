"""TMeasy tyre forces (Hirschberg, Rill, Weinfurter, "Tire model TMeasy", Vehicle System Dynamics 45
sup1, 2007; Rill, *Road Vehicle Dynamics*, CRC 2011, chapter 3), per tyre, flat road, no camber force.

Slips (Rill 2011, chapter 3, longitudinal and lateral slip): with the wheel centre's velocity v_x along and v_y across the wheel in
the road plane [m/s], the spin Omega [rad/s] and the dynamic rolling radius r_D [m],

    s_x = (r_D Omega - v_x) / (r_D |Omega| + v_N),     s_y = -v_y / (r_D |Omega| + v_N)

(v_N [m/s] a small fictitious velocity that keeps the slips finite at rest). A positive s_x drives, a positive
s_y pushes the tyre to the left (ISO 8855 signs of the project).

Each direction has a characteristic from five data: the initial slope dF0 [N], the slip s_M and
force F_M of its maximum, and the slip s_S from which it slides at F_S [N]. They are given at the
nominal load F_N and at 2 F_N; in between the forces follow a parabola through the origin, the slips
a straight line (Rill 2011, chapter 3, wheel-load influence):

    Y(F_z) = (F_z / F_N) (2 Y_1 - Y_2 / 2 - (Y_1 - Y_2 / 2) F_z / F_N)      for dF0, F_M, F_S
    s(F_z) = s_1 + (s_2 - s_1) (F_z / F_N - 1)                              for s_M, s_S

Combined slip (Rill 2011, chapter 3, combined forces; Hirschberg et al. 2007): the slips are normalised so that both directions reach
their maxima at about the same normalised slip,

    sx_hat = s_xM / (s_xM + s_yM) + (F_xM / dF_x0) / (F_xM / dF_x0 + F_yM / dF_y0)   (sy_hat alike)
    s = sqrt((s_x / sx_hat)^2 + (s_y / sy_hat)^2),  cos(phi) = s_x / (sx_hat s),  sin(phi) = s_y / (sy_hat s)

and one generalised characteristic F(s) is built from the directions' data blended by phi:
dF0 = sqrt((dF_x0 sx_hat cos)^2 + (dF_y0 sy_hat sin)^2), s_M = sqrt((s_xM / sx_hat cos)^2 +
(s_yM / sy_hat sin)^2), F_M = sqrt((F_xM cos)^2 + (F_yM sin)^2), s_S and F_S like s_M and F_M. The
characteristic (the rational function and cubic blend of TMeasy):

    s <= s_M:        F = s_M dF0 q / (1 + q (q + dF0 s_M / F_M - 2)),   q = s / s_M
    s_M < s <= s_S:  F = F_M - (F_M - F_S) q^2 (3 - 2 q),               q = (s - s_M) / (s_S - s_M)
    s > s_S:         F = F_S

    F_x = F cos(phi),  F_y = F sin(phi)

First-order dynamics (a simplification of Rill 2011, chapter 3, first-order tyre dynamics: the tyre's horizontal compliance
c_x, c_y [N/m] in series with the steady-state force): each force follows its steady-state value with
the relaxation length sigma = dF0(F_z) / c [m], i.e. with the time constant sigma / (r_D |Omega| + v_N).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from truck_contract.parameter_fields import ParameterError

DATA_DIR = Path(__file__).with_name("data")
LOW_SPEED = 0.1  # m/s, v_N of the slips' denominators


@dataclass(frozen=True)
class Characteristic:
    """One direction's five TMeasy data at F_N and at 2 F_N (first, second of each pair)."""

    dF0: tuple[float, float]  # N, initial slope dF/ds at s = 0
    s_M: tuple[float, float]  # -, slip of the maximum
    F_M: tuple[float, float]  # N, the maximum
    s_S: tuple[float, float]  # -, slip from which the tyre slides
    F_S: tuple[float, float]  # N, the sliding force

    def at_load(self, load_ratio):
        """(dF0, s_M, F_M, s_S, F_S) at F_z / F_N = `load_ratio` (arrays)."""
        def force(pair):
            y1, y2 = pair
            return load_ratio * (2.0 * y1 - 0.5 * y2 - (y1 - 0.5 * y2) * load_ratio)

        def slip(pair):
            s1, s2 = pair
            return np.maximum(s1 + (s2 - s1) * (load_ratio - 1.0), 0.2 * s1)

        s_M, s_S = slip(self.s_M), slip(self.s_S)
        return force(self.dF0), s_M, force(self.F_M), np.maximum(s_S, 1.05 * s_M), force(self.F_S)


@dataclass(frozen=True)
class TMeasyTyre:
    """One tyre: geometry, vertical and horizontal compliance, the two characteristics."""

    unloaded_radius: float        # m
    vertical_stiffness: float     # N/m
    vertical_damping: float       # N.s/m
    longitudinal_stiffness: float  # N/m, c_x of the first-order dynamics
    lateral_stiffness: float      # N/m, c_y
    rolling_resistance: float     # -, rolling-resistance moment / (F_z r)
    nominal_load: float           # N, F_N
    longitudinal: Characteristic
    lateral: Characteristic

    @classmethod
    def load(cls, name: str) -> "TMeasyTyre":
        """The bundled tyre `data/<name>.toml`; ParameterError naming what is missing or not positive."""
        path = DATA_DIR / f"{name}.toml"
        if not path.is_file():
            raise ParameterError(f"tyre data '{name}' not found in {DATA_DIR}")
        with path.open("rb") as stream:
            data = tomllib.load(stream)
        values = {k: v["value"] for k, v in data.items() if isinstance(v, dict) and "value" in v}
        try:
            characteristic = {
                direction: Characteristic(**{f.name: tuple(values.pop(f"{f.name}_{axis}"))
                                             for f in fields(Characteristic)})
                for direction, axis in (("longitudinal", "x"), ("lateral", "y"))}
            tyre = cls(**values, **characteristic)
        except (KeyError, TypeError) as exc:
            raise ParameterError(f"tyre data '{name}': {exc}") from None
        for f in fields(cls):
            value = getattr(tyre, f.name)
            numbers = value if isinstance(value, (int, float)) else \
                [x for g in fields(Characteristic) for x in getattr(value, g.name)]
            if not np.all(np.asarray(numbers, dtype=float) > 0.0):
                raise ParameterError(f"tyre data '{name}': '{f.name}' = {value!r} must be > 0")
        return tyre

    def slip_stiffness(self, F_z):
        """The longitudinal characteristic's initial slope dF0_x [N] (per unit slip) under the load F_z [N]."""
        return float(self.longitudinal.at_load(F_z / self.nominal_load)[0])

    def dynamic_radius(self, static_radius):
        """r_D [m] from the loaded radius [m]: 2/3 of the unloaded plus 1/3 of the loaded (Rill 2011, chapter 3,
        dynamic rolling radius)."""
        return (2.0 * self.unloaded_radius + static_radius) / 3.0

    def steady_forces(self, F_z, s_x, s_y):
        """Steady-state (F_x, F_y) [N] of tyres under loads F_z [N] at slips s_x, s_y [-] (arrays),
        and the relaxation lengths (sigma_x, sigma_y) [m]. No force without load."""
        load = np.maximum(F_z, 1e-3 * self.nominal_load)
        ratio = load / self.nominal_load
        dFx0, sxM, FxM, sxS, FxS = self.longitudinal.at_load(ratio)
        dFy0, syM, FyM, syS, FyS = self.lateral.at_load(ratio)
        ax, ay = FxM / dFx0, FyM / dFy0
        sx_hat = sxM / (sxM + syM) + ax / (ax + ay)
        sy_hat = syM / (sxM + syM) + ay / (ax + ay)
        sxn, syn = s_x / sx_hat, s_y / sy_hat
        s = np.hypot(sxn, syn)
        moving = s > 1e-12
        safe = np.where(moving, s, 1.0)
        c, sn = np.where(moving, sxn / safe, 1.0), np.where(moving, syn / safe, 0.0)
        dF0 = np.hypot(dFx0 * sx_hat * c, dFy0 * sy_hat * sn)
        s_M = np.hypot(sxM / sx_hat * c, syM / sy_hat * sn)
        F_M = np.hypot(FxM * c, FyM * sn)
        s_S = np.hypot(sxS / sx_hat * c, syS / sy_hat * sn)
        F_S = np.hypot(FxS * c, FyS * sn)
        q = s / s_M
        rising = s_M * dF0 * q / (1.0 + q * (q + dF0 * s_M / F_M - 2.0))
        p = np.clip((s - s_M) / (s_S - s_M), 0.0, 1.0)
        falling = F_M - (F_M - F_S) * p * p * (3.0 - 2.0 * p)
        F = np.where(s <= s_M, rising, falling) * (F_z > 0.0)
        return F * c, F * sn, (dFx0 / self.longitudinal_stiffness, dFy0 / self.lateral_stiffness)

    def slips(self, v_x, v_y, omega, r_D):
        """(s_x, s_y) [-] and the transport velocity r_D |Omega| + v_N [m/s]."""
        transport = r_D * np.abs(omega) + LOW_SPEED
        return (r_D * omega - v_x) / transport, -v_y / transport, transport

    def max_friction(self) -> float:
        """F_M / F_N at the nominal load, the larger direction [-] (for checks)."""
        return max(self.longitudinal.F_M[0], self.lateral.F_M[0]) / self.nominal_load


def relax(force, steady, transport, sigma, dt: float):
    """The force after dt [s] of first-order lag towards `steady` with time constant sigma / transport."""
    return steady + (force - steady) * np.exp(-dt * transport / sigma)

