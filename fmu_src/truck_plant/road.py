"""Road profiles: flat, or ISO 8608 random roughness of class A to D for the two wheel tracks.

ISO 8608 gives the displacement power spectral density G_d(n) = G_d(n0) (n / n0)^-2 with
n0 = 0.1 cycle/m and, for the classes' geometric means, G_d(n0) = 16, 64, 256, 1024 x 1e-6 m3
(A, B, C, D). A track is synthesised as a sum of cosines (harmonic superposition, ISO 8608
annex / Cebon 1999): h(s) = sum_i sqrt(2 G_d(n_i) dn_i) cos(2 pi n_i s + phi_i), n_i in
log-spaced bins over 0.011-2.83 cycle/m (wavelengths 0.35-90 m), random phases from `seed`. Left and
right tracks have independent phases; the rear axle meets the same profile as the front one,
a wheelbase later, because both evaluate the profile at their own travelled distance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from truck_contract.codes import RoadClass

ISO8608_G0 = {RoadClass.A: 16e-6, RoadClass.B: 64e-6, RoadClass.C: 256e-6, RoadClass.D: 1024e-6}
"""m3, G_d(n0) of each class, the geometric mean of its band (ISO 8608)."""
N0 = 0.1  # cycle/m


@dataclass
class RoadProfile:
    """Heights and slopes of the left and right wheel tracks as functions of distance s [m]."""

    road_class: RoadClass = RoadClass.FLAT
    seed: int = 0
    n_components: int = 400

    def __post_init__(self) -> None:
        self.road_class = RoadClass(self.road_class)  # a ValueError names the code if it is not one
        if self.road_class == RoadClass.FLAT:
            self._amplitudes = np.zeros((2, 0))
            self._wavenumbers = np.zeros(0)
            self._phases = np.zeros((2, 0))
            return
        edges = np.geomspace(0.011, 2.83, self.n_components + 1)  # cycle/m, log-spaced bins
        n = np.sqrt(edges[:-1] * edges[1:])                        # bin centres
        dn = np.diff(edges)
        G = ISO8608_G0[self.road_class] * (n / N0) ** -2.0
        rng = np.random.default_rng(self.seed)
        self._wavenumbers = 2.0 * np.pi * n                        # rad/m
        self._amplitudes = np.tile(np.sqrt(2.0 * G * dn), (2, 1))  # m
        self._phases = rng.uniform(0.0, 2.0 * np.pi, (2, self.n_components))

    def height_and_slope(self, s_left, s_right):
        """(heights [m], slopes dh/ds [-]) of the left and right tracks at distances s [m]."""
        if self._wavenumbers.size == 0:
            zero = np.zeros(np.shape(s_left))
            return (zero, zero), (zero, zero)
        out_h, out_dh = [], []
        for side, s in enumerate((s_left, s_right)):
            angle = np.multiply.outer(np.asarray(s, dtype=float), self._wavenumbers) + self._phases[side]
            out_h.append(np.cos(angle) @ self._amplitudes[side])
            out_dh.append(-(np.sin(angle) * self._wavenumbers) @ self._amplitudes[side])
        return tuple(out_h), tuple(out_dh)

    def variance(self) -> float:
        """Variance of the synthesised profile [m2] (the integral of G_d over the band)."""
        return float(np.sum(self._amplitudes[0] ** 2) / 2.0)
