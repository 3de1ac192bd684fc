"""Sensor profiles of docs/method.md section 8: `ideal` (exact, every step) and `realistic` (CAN).

`realistic`: the inputs travel in the J1939 messages of `j1939_profile` (the one table of
periods, positions and resolutions, from which the build also writes the DBC). A frame of
each message is sent at every multiple of its period; its signals are computed from the
exact inputs plus Gaussian noise (reproducible from `seed`) through the truck's CAN mapping
(`can_mapping.signal_values`), put on the frame's grid (raw integer x factor + offset, within
the signal's range), held until the next frame, and turned back into the estimator's inputs
with `can_mapping.estimator_inputs`, the conversion a replay of a recorded log uses. The noise
levels below are section 8's, the only place they are written in code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from truck_contract.codes import SensorProfile
from truck_contract.signals import INPUT_NAMES

from .can_mapping import INPUT_SIGNALS, MESSAGE_INPUTS, estimator_inputs, input_resolution, signal_values
from .j1939_profile import MESSAGE_BY_NAME, MESSAGES
from .parameters import TruckDescription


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


def sensor_noise(truck: TruckDescription) -> dict[str, tuple[float, float]]:
    """Section 8's noise, 1 sigma, per input: (absolute [SI unit], relative to the reading [-])."""
    v, can = truck.vehicle, truck.can
    noise = {"delta": (0.002 / can.steering_ratio, 0.0), "yaw_rate": (0.002, 0.0), "a_y": (0.02, 0.0),
             "a_x": (0.02, 0.0), "omega_f": (0.0, 0.0), "omega_r": (0.0, 0.0), "T_f": (0.0, 0.01),
             "T_r": (0.0, 0.01)}
    for corner, area in (("fl", can.bellow_area_front), ("fr", can.bellow_area_front),
                         ("rl", can.bellow_area_rear), ("rr", can.bellow_area_rear)):
        noise[f"F_s_{corner}"] = (1000.0 * area, 0.0)  # 1 kPa
    for axle, half_track in (("f", v.l_t_f), ("r", v.l_t_r)):
        # two accelerometers per axle at +-l_t: heave is their mean, roll their difference / (2 l_t)
        noise[f"a_z_{axle}"] = (0.05 / math.sqrt(2.0), 0.0)
        noise[f"a_phi_{axle}"] = (0.05 * math.sqrt(2.0) / (2.0 * half_track), 0.0)
    return noise


def realistic_signals(truck: TruckDescription) -> dict[str, CanSignal]:
    """Per input: its message and signal, period, resolution (one bit, in the input's SI unit) and noise."""
    noise = sensor_noise(truck)
    table = {}
    for name in INPUT_NAMES:
        message, signal = INPUT_SIGNALS[name][0]
        spn = MESSAGE_BY_NAME[message].signal(signal).spn
        carrier = f"{message} {signal}" + (f" (SPN {spn})" if spn else " (proprietary)")
        table[name] = CanSignal(carrier, MESSAGE_BY_NAME[message].period, input_resolution(truck.can, name),
                                *noise[name])
    return table


class SensorModel:
    """Turns the plant's exact signals into what the estimator receives."""

    def __init__(self, truck: TruckDescription, profile: SensorProfile = SensorProfile.IDEAL, seed: int = 0,
                 exact_signals: frozenset[str] = frozenset()) -> None:
        """`exact_signals`: inputs delivered exactly even in the realistic profile (for studies
        of which signal limits the estimate)."""
        self.profile = SensorProfile(profile)
        self.mapping = truck.can
        self.table = realistic_signals(truck)
        self.exact_signals = exact_signals
        self.rng = np.random.default_rng(seed)
        self._held: dict[tuple[str, str], float] = {}   # (message, signal) -> value of its last frame
        self._frame: dict[str, int] = {}                # message -> number of its last frame

    def measure(self, t: float, exact: dict[str, float]) -> dict[str, float]:
        """The estimator inputs at time t [s] from the exact values (by estimator input name).

        Realistic profile: a frame of each message is sent at every multiple of its period;
        between frames the last received value is held.
        """
        if self.profile == SensorProfile.IDEAL:
            return {name: exact[name] for name in INPUT_NAMES}
        for message in MESSAGES:  # in table order: EBC1 (brake pedal) before EEC1, which uses it
            frame = math.floor(t / message.period + 1e-6)
            if self._frame.get(message.name) == frame:
                continue
            noisy = dict(exact)
            for name in MESSAGE_INPUTS[message.name]:
                signal = self.table[name]
                noise = signal.noise + signal.noise_relative * abs(exact[name])
                if noise > 0.0:
                    noisy[name] = exact[name] + noise * self.rng.standard_normal()
            for name, value in signal_values(self.mapping, message.name, noisy, self._held).items():
                self._held[message.name, name] = message.signal(name).quantise(value)
            self._frame[message.name] = frame
        out = estimator_inputs(self.mapping, self._held)
        for name in self.exact_signals:
            out[name] = exact[name]
        return {name: out[name] for name in INPUT_NAMES}
