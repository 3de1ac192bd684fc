"""Magic Formula tyre (Pacejka, MF-Tyre 5.x pure slip), combined slip by normalised slip.

Pure slip, per tyre, ISO signs, flat road, no camber (Pacejka, *Tyre and Vehicle Dynamics*,
section 4.3.2):

    dfz = (F_z - F_z0) / F_z0
    F_x0 = D_x sin(C_x atan(B_x k - E_x (B_x k - atan(B_x k))))   k: longitudinal slip
    D_x = (PDX1 + PDX2 dfz) F_z,  K_x = F_z (PKX1 + PKX2 dfz) exp(PKX3 dfz),  B_x = K_x / (C_x D_x)
    F_y0 = -D_y sin(C_y atan(B_y a - E_y (B_y a - atan(B_y a))))  a: tan of the slip angle
    D_y = (PDY1 + PDY2 dfz) F_z,  K_y = PKY1 F_z0 sin(2 atan(F_z / (PKY2 F_z0))),  B_y = K_y / (C_y D_y)

Combined slip (the friction-ellipse method of the source file, FE_METHOD = 'YES'): slips are
normalised by the slip at which each pure-slip force peaks, rho = |(k / k_peak, a / a_peak)|,
and each force is its pure-slip value at rho times the share of its normalised slip, so the
resultant stays within the friction ellipse (|F_x / D_x|^2 + |F_y / D_y|^2 <= 1).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DATA_DIR = Path(__file__).with_name("data")
RELAXATION_LOAD_FLOOR = 0.2  # -, the longitudinal relaxation length's load ratio at least this


@dataclass(frozen=True)
class MagicFormulaTyre:
    """Coefficients of one tyre (names of the .tir file), SI units."""

    unloaded_radius: float      # m
    vertical_stiffness: float   # N/m
    vertical_damping: float     # N.s/m
    nominal_load: float         # N
    PCX1: float
    PDX1: float
    PDX2: float
    PEX1: float
    PEX2: float
    PEX3: float
    PKX1: float
    PKX2: float
    PKX3: float
    PCY1: float
    PDY1: float
    PDY2: float
    PEY1: float
    PEY2: float
    PKY1: float
    PKY2: float
    relaxation_length_longitudinal: float  # m
    relaxation_length_lateral: float       # m
    rolling_resistance: float              # rolling-resistance moment / (F_z r), -

    @classmethod
    def load(cls, name: str = "goodyear_g275msa_335_65R22_5", load_scale: float = 1.0,
             radius_scale: float = 1.0) -> "MagicFormulaTyre":
        """Load a bundled coefficient file; `load_scale` scales the nominal load (the .tir LFZO)
        and the vertical stiffness, `radius_scale` the radius and relaxation lengths."""
        with (DATA_DIR / f"{name}.toml").open("rb") as stream:
            data = tomllib.load(stream)
        values = {k: v["value"] for k, v in data.items() if k != "meta"}
        values["nominal_load"] *= load_scale
        values["vertical_stiffness"] *= load_scale / radius_scale
        values["vertical_damping"] *= load_scale / radius_scale
        for key in ("unloaded_radius", "relaxation_length_longitudinal", "relaxation_length_lateral"):
            values[key] *= radius_scale
        return cls(**values)

    def _peak_slip(self, B: np.ndarray, C: float, E: np.ndarray) -> np.ndarray:
        """Slip at which D sin(C atan(B s - E (B s - atan(B s)))) peaks (C > 1), or a large
        slip where it has practically saturated (C <= 1)."""
        if C <= 1.0:
            return 3.0 / B
        # peak where the argument of sin equals pi/2: B s - E (B s - atan(B s)) = tan(pi / (2 C))
        target = math.tan(math.pi / (2.0 * C))
        s = target / B
        for _ in range(4):  # Newton on g(s) = B s - E (B s - atan(B s)) - target
            Bs = B * s
            g = Bs - E * (Bs - np.arctan(Bs)) - target
            dg = B - E * (B - B / (1.0 + Bs * Bs))
            s = s - g / dg
        return s

    def forces(self, F_z, slip_longitudinal, slip_lateral):
        """(F_x, F_y) [N] of tyres under load F_z [N] (arrays, broadcast), combined slip.

        `slip_longitudinal` k = (omega r - v_x) / |v_x| [-], `slip_lateral` a = v_y / |v_x| [-]
        (tan of the slip angle, positive when the contact point slides to the left, which makes
        F_y negative). F_z <= 0 gives zero forces (lift-off).
        """
        F_z = np.maximum(F_z, 0.0)
        load = np.maximum(F_z, 1e-3 * self.nominal_load)
        dfz = (load - self.nominal_load) / self.nominal_load
        C_x = self.PCX1
        D_x = (self.PDX1 + self.PDX2 * dfz) * load
        E_x = np.minimum(self.PEX1 + self.PEX2 * dfz + self.PEX3 * dfz * dfz, 1.0)
        K_x = self.longitudinal_slip_stiffness(load)
        B_x = K_x / (C_x * D_x)
        C_y = self.PCY1
        D_y = (self.PDY1 + self.PDY2 * dfz) * load
        E_y = np.minimum(self.PEY1 + self.PEY2 * dfz, 1.0)
        K_y = self.PKY1 * self.nominal_load * np.sin(2.0 * np.arctan(load / (self.PKY2 * self.nominal_load)))
        B_y = K_y / (C_y * D_y)

        k_peak = self._peak_slip(B_x, C_x, E_x)
        a_peak = self._peak_slip(B_y, C_y, E_y)
        k_n, a_n = slip_longitudinal / k_peak, slip_lateral / a_peak
        rho = np.sqrt(k_n * k_n + a_n * a_n)
        safe = np.where(rho > 1e-12, rho, 1.0)
        share_x, share_y = np.where(rho > 1e-12, k_n / safe, 1.0), np.where(rho > 1e-12, a_n / safe, 1.0)
        # pure-slip curves evaluated at the combined normalised slip
        sx, sy = rho * k_peak, rho * a_peak
        F_x0 = D_x * np.sin(C_x * np.arctan(B_x * sx - E_x * (B_x * sx - np.arctan(B_x * sx))))
        F_y0 = D_y * np.sin(C_y * np.arctan(B_y * sy - E_y * (B_y * sy - np.arctan(B_y * sy))))
        scale = np.where(F_z > 0.0, 1.0, 0.0)
        # for small slips this reduces to the pure-slip values (share -> 1 on the single slip)
        return scale * F_x0 * share_x, -scale * F_y0 * share_y

    def longitudinal_slip_stiffness(self, F_z):
        """dF_x / dk at zero slip [N] under the load F_z [N] (> 0): K_x = F_z (PKX1 + PKX2 dfz) exp(PKX3 dfz)."""
        dfz = (F_z - self.nominal_load) / self.nominal_load
        return F_z * (self.PKX1 + self.PKX2 * dfz) * np.exp(self.PKX3 * dfz)

    def longitudinal_relaxation_length(self, F_z):
        """sigma_x [m] under the load F_z [N]: the set's value at the nominal load times F_z / F_z0 (MF-Tyre 6's
        PTX1 term alone: sigma = K_x / c_x, the slip stiffness over the carcass's longitudinal stiffness, and K_x
        grows with the load), at least RELAXATION_LOAD_FLOOR of it (RK4's stability on a wheel that lifts)."""
        return self.relaxation_length_longitudinal * np.maximum(F_z / self.nominal_load, RELAXATION_LOAD_FLOOR)

    def cornering_stiffness(self, F_z) -> float:
        """dF_y / d(slip angle) at zero slip [N/rad] (positive number)."""
        return float(self.PKY1 * self.nominal_load * np.sin(2.0 * np.arctan(F_z / (self.PKY2 * self.nominal_load))))

    def friction(self, F_z):
        """(mu_x, mu_y): peak friction coefficients at load F_z [N]."""
        dfz = (F_z - self.nominal_load) / self.nominal_load
        return self.PDX1 + self.PDX2 * dfz, self.PDY1 + self.PDY2 * dfz
