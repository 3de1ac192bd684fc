"""Sensor profiles of docs/method.md section 8: `ideal` (exact, every step) and `realistic` (CAN).

`realistic`: each estimator input is sampled at the period of the CAN message that carries
it and held between frames, quantised at that message's resolution and given Gaussian noise
(reproducible from `seed`). The table below is section 8's, the only place it is written in
code; resolutions and noise are converted to the signal's SI unit with the vehicle's scales.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from truck_contract.codes import SensorProfile
from truck_contract.signals import INPUT_NAMES

from .parameters import TruckDescription

KMH = 1.0 / 3.6  # m/s per km/h


@dataclass(frozen=True)
class CanSignal:
    """How one input reaches the estimator: carrier, period [s], resolution and noise [SI unit].

    `noise_relative` is a noise proportional to the reading (1 sigma, fraction).
    """

    carrier: str
    period: float
    resolution: float
    noise: float
    noise_relative: float = 0.0


def realistic_signals(truck: TruckDescription) -> dict[str, CanSignal]:
    """Section 8's table in SI units for `truck` (steering ratio, rolling radii, torque scales)."""
    v, p = truck.vehicle, truck.plant
    wheel_speed_f = CanSignal("HRW wheel speeds (SPN 1592-1595)", 0.020, KMH / 256.0 / v.r_w_f, 0.0)
    wheel_speed_r = CanSignal("HRW wheel speeds (SPN 1592-1595)", 0.020, KMH / 256.0 / v.r_w_r, 0.0)
    table = {
        "delta": CanSignal("VDC2 steering wheel angle (SPN 1807) / steering ratio", 0.010,
                           1.0 / 1024.0 / p.steering_ratio, 0.002 / p.steering_ratio),
        "yaw_rate": CanSignal("VDC2 yaw rate (SPN 1808)", 0.010, 1.0 / 8192.0, 0.002),
        "a_y": CanSignal("VDC2 lateral acceleration (SPN 1809)", 0.010, 1.0 / 2048.0, 0.02),
        "a_x": CanSignal("VDC2 longitudinal acceleration (SPN 1810)", 0.010, 0.1, 0.02),
        "omega_f": wheel_speed_f,
        "omega_r": wheel_speed_r,
        "T_f": CanSignal("EEC1 / brake pressure, % of reference torque", 0.010, 0.01 * p.T_ref_f, 0.0, 0.01),
        "T_r": CanSignal("EEC1 actual engine torque (SPN 513) x ratio", 0.010, 0.01 * p.T_ref_r, 0.0, 0.01),
    }
    for corner, area in (("fl", p.A_s_f), ("fr", p.A_s_f), ("rl", p.A_s_r), ("rr", p.A_s_r)):
        table[f"F_s_{corner}"] = CanSignal("ASC4 bellow pressure (SPN 1725-1728) x area", 0.100, 100.0 * area,
                                           1000.0 * area)
    for axle, half_track in (("f", v.l_t_f), ("r", v.l_t_r)):
        # two accelerometers per axle at +-l_t: heave is their mean, roll their difference / (2 l_t)
        table[f"a_z_{axle}"] = CanSignal("axle accelerometers (not J1939)", 0.001, 0.0, 0.05 / math.sqrt(2.0))
        table[f"a_phi_{axle}"] = CanSignal("axle accelerometers (not J1939)", 0.001, 0.0,
                                           0.05 * math.sqrt(2.0) / (2.0 * half_track))
    return table


class SensorModel:
    """Turns the plant's exact signals into what the estimator receives."""

    def __init__(self, truck: TruckDescription, profile: SensorProfile = SensorProfile.IDEAL, seed: int = 0,
                 exact_signals: frozenset[str] = frozenset()) -> None:
        """`exact_signals`: inputs delivered exactly even in the realistic profile (for studies
        of which signal limits the estimate)."""
        self.profile = SensorProfile(profile)
        self.table = realistic_signals(truck)
        self.exact_signals = exact_signals
        self.rng = np.random.default_rng(seed)
        self._held: dict[str, float] = {}
        self._frame: dict[str, int] = {}

    def measure(self, t: float, exact: dict[str, float]) -> dict[str, float]:
        """The estimator inputs at time t [s] from the exact values (by estimator input name).

        Realistic profile: a frame of each message is sent at every multiple of its period;
        between frames the last received value is held.
        """
        if self.profile == SensorProfile.IDEAL:
            return {name: exact[name] for name in INPUT_NAMES}
        out = {}
        for name in INPUT_NAMES:
            if name in self.exact_signals:
                out[name] = exact[name]
                continue
            signal = self.table[name]
            frame = math.floor(t / signal.period + 1e-6)
            if self._frame.get(name) != frame:
                value = exact[name]
                noise = signal.noise + signal.noise_relative * abs(value)
                if noise > 0.0:
                    value += noise * self.rng.standard_normal()
                if signal.resolution > 0.0:
                    value = signal.resolution * round(value / signal.resolution)
                self._held[name] = value
                self._frame[name] = frame
            out[name] = self._held[name]
        return out
