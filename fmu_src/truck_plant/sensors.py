"""Sensor profiles of docs/method.md section 8: `ideal` (exact, every step) and `realistic` (CAN).

`realistic`: the inputs travel in the J1939 messages of `j1939_profile` (the one table of
periods, positions and resolutions, from which the build also writes the DBC). A frame of
each message is sent at every multiple of its period; its signals are computed from the
exact inputs plus Gaussian noise (reproducible from `seed`) through the truck's CAN mapping
(`can_mapping.signal_values`), put on the frame's grid (raw integer x factor + offset, within
the signal's range), held until the next frame, and turned back into the estimator's inputs
with `can_mapping.estimator_inputs`, the conversion a replay of a recorded log uses. The noise
levels below are section 8's, the only place they are written in code.

What the sensor layer carries from one sample to the next is `SensorState`: the number of each
message's last frame, each signal's value in it, and the noise generator's state (numpy's PCG64:
its 128-bit state as four 32-bit words, which float64 holds exactly, so that a restored layer
draws the same noise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, NamedTuple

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


def _record(name: str, fields) -> type:
    """A NamedTuple of floats, one per (field, unit), each 0.0 by default."""
    record = NamedTuple(name, [(field, Annotated[float, unit]) for field, unit in fields])
    record.__new__.__defaults__ = (0.0,) * len(record._fields)
    return record


HELD_SIGNALS = tuple(dict.fromkeys(key for keys in INPUT_SIGNALS.values() for key in keys))  # (message, signal)
MessageFrames = _record("MessageFrames", [(message.name, "-") for message in MESSAGES])
HeldSignals = _record("HeldSignals", [(f"{message}_{signal}", MESSAGE_BY_NAME[message].signal(signal).unit)
                                      for message, signal in HELD_SIGNALS])
_WORD = 2 ** 32


class NoiseGeneratorState(NamedTuple):
    """numpy's PCG64 generator of the noise; its increment follows from the seed."""

    state: Annotated[tuple, "-"] = (0.0,) * 4  # the 128-bit state, 32 bits an entry, most significant first
    has_uint32: Annotated[float, "-"] = 0.0    # 1.0: half of a 64-bit draw is kept for the next 32-bit one
    uinteger: Annotated[float, "-"] = 0.0      # that half


class SensorState(NamedTuple):
    """What the realistic profile keeps between samples (nothing is used by the ideal one)."""

    sent: Annotated[float, "-"] = 0.0          # 1.0 once the first frames were sent
    frame: MessageFrames = MessageFrames()      # the number of each message's last frame
    held: HeldSignals = HeldSignals()           # each signal's value in its last frame [signal unit]
    noise: NoiseGeneratorState = NoiseGeneratorState()


def _whole(value: float, end: float, what: str) -> int:
    """`value` as an int, if it is a whole number in [0, end); ValueError naming `what` otherwise."""
    if not (float(value).is_integer() and 0 <= value < end):
        raise ValueError(f"{what} = {value!r}, not a whole number in [0, {end})")
    return int(value)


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

    def get_state(self) -> SensorState:
        if not self._frame:
            return SensorState(noise=self._noise_state())
        return SensorState(1.0, MessageFrames(*(float(self._frame[m.name]) for m in MESSAGES)),
                           HeldSignals(*(self._held[key] for key in HELD_SIGNALS)), self._noise_state())

    def set_state(self, state: SensorState) -> None:
        """Restore a state of `get_state`; ValueError, naming the value, if it is not one."""
        sent = _whole(state.sent, 2, "sensors.sent")
        frames = {m.name: frame for m, frame in zip(MESSAGES, state.frame)}
        for name, frame in frames.items():
            if not float(frame).is_integer():
                raise ValueError(f"sensors.frame.{name} = {frame!r}, not a whole number")
        noise = state.noise
        words = [_whole(word, _WORD, f"sensors.noise.state[{i}]") for i, word in enumerate(noise.state)]
        generator = dict(self.rng.bit_generator.state)
        generator["state"] = {"state": sum(word << 32 * (3 - i) for i, word in enumerate(words)),
                              "inc": generator["state"]["inc"]}
        generator["has_uint32"] = _whole(noise.has_uint32, 2, "sensors.noise.has_uint32")
        generator["uinteger"] = _whole(noise.uinteger, _WORD, "sensors.noise.uinteger")
        self.rng.bit_generator.state = generator
        self._frame = {name: int(frame) for name, frame in frames.items()} if sent else {}
        self._held = dict(zip(HELD_SIGNALS, state.held)) if sent else {}

    def _noise_state(self) -> NoiseGeneratorState:
        generator = self.rng.bit_generator.state
        state = generator["state"]["state"]
        return NoiseGeneratorState(tuple(float(state >> 32 * (3 - i) & (_WORD - 1)) for i in range(4)),
                                   float(generator["has_uint32"]), float(generator["uinteger"]))
