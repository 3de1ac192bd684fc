"""The CAN messages that carry the estimator's inputs (docs/method.md section 8): one table.

Everything the bus says about a signal is written here once: parameter group number (PGN),
priority, default source address, period, and per signal its SPN, position, length, factor,
offset, range and unit. Three users read it:

- the plant's sensor layer (`sensors.py`): each message is sampled at its period and each
  signal quantised on this table's grid (raw integer x factor + offset, clamped to the range),
  so that what the plant delivers is exactly what a frame can carry;
- the build (`fmu_build/can_database.py`) writes `dist/truck_j1939.dbc` from it;
- the harness encodes and decodes frames with that DBC (cantools), never with this table.

Sources. The standard messages are SAE J1939-71 / the J1939 Digital Annex (J1939DA): PGN,
default priority, SPN, byte position, resolution, offset and data range as published there
(VDC2, HRW, EEC1, EBC1, ASC4). Where this project departs from J1939 it says so in the
message's `note`: the transmission rates of SPEC 8 (EBC1 at 10 ms instead of J1939-71's
100 ms, so that the axle torques keep SPEC 8's 10 ms), and the axle accelerometers, which
J1939 does not define, in a proprietary-B message (PGN 0xFF10, J1939-21 PDU2 proprietary
range 0xFF00-0xFFFF). A J1939 parameter's valid raw values end at 0xFA (1 byte) or 0xFAFF
(2 bytes); above are the error and not-available codes, which no frame of the plant carries.
Byte order is J1939's (little endian, "Intel"); bit positions count from bit 0 of byte 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class J1939Signal:
    """One parameter of a message: raw integer `length` bits from `start_bit`, value = raw x factor + offset."""

    name: str          # DBC signal name
    spn: int           # suspect parameter number (J1939DA); 0: proprietary, none
    start_bit: int     # bit 0 of byte 1 is 0 (little endian)
    length: int        # bits
    factor: float      # unit per bit
    offset: float      # unit
    minimum: float     # unit, the data range
    maximum: float     # unit
    unit: str
    description: str

    @property
    def raw_limits(self) -> tuple[int, int]:
        """Smallest and largest raw value inside the data range."""
        return (math.ceil((self.minimum - self.offset) / self.factor - 1e-9),
                math.floor((self.maximum - self.offset) / self.factor + 1e-9))

    def raw(self, value: float) -> int:
        """The raw integer a frame carries for `value` [unit]: nearest grid point, clamped to the range."""
        low, high = self.raw_limits
        return min(max(round((value - self.offset) / self.factor), low), high)

    def value(self, raw: int) -> float:
        """The physical value [unit] of a raw integer (as cantools decodes it: raw * factor + offset)."""
        return raw * self.factor + self.offset

    def quantise(self, value: float) -> float:
        """`value` as a frame delivers it: on the grid, within the range."""
        return self.value(self.raw(value))


@dataclass(frozen=True)
class J1939Message:
    """One parameter group as this project's trucks send it."""

    name: str
    pgn: int              # parameter group number
    priority: int         # 0 (highest) .. 7, the J1939 default
    source_address: int   # default sender (a truck's CAN mapping may state another)
    sender: str           # DBC node name of the default sender
    period: float         # s, transmission period
    signals: tuple[J1939Signal, ...]
    description: str
    note: str = ""        # where this project departs from J1939

    @property
    def frame_id(self) -> int:
        """29-bit identifier with the default source address (PDU2: the PGN's low byte is the group extension)."""
        return frame_id(self.priority, self.pgn, self.source_address)

    def signal(self, name: str) -> J1939Signal:
        return next(s for s in self.signals if s.name == name)


def frame_id(priority: int, pgn: int, source_address: int) -> int:
    """29-bit J1939 identifier: priority (3 bits), PGN (18 bits incl. EDP, DP, PF, PS), source address (8 bits)."""
    return (priority & 0x7) << 26 | (pgn & 0x3FFFF) << 8 | (source_address & 0xFF)


def pgn_of(identifier: int) -> int:
    """The PGN of a 29-bit identifier (PDU1, PF < 240: the PS byte is a destination, not part of the PGN)."""
    pgn = (identifier >> 8) & 0x3FFFF
    return pgn & 0x3FF00 if (pgn >> 8) & 0xFF < 240 else pgn


def _spn(name, spn, start_bit, length, factor, offset, minimum, maximum, unit, description):
    return J1939Signal(name, spn, start_bit, length, factor, offset, minimum, maximum, unit, description)


MESSAGES: tuple[J1939Message, ...] = (
    J1939Message(
        "VDC2", 61449, 6, 0x0B, "Brakes", 0.010, (
            _spn("SteerWheelAngle", 1807, 0, 16, 1 / 1024, -31.374, -31.374, 31.374, "rad",
                 "Steering wheel angle, positive counterclockwise (to the left)"),
            _spn("YawRate", 1808, 24, 16, 1 / 8192, -3.92, -3.92, 3.92, "rad/s",
                 "Yaw rate, positive counterclockwise seen from above"),
            _spn("LateralAcceleration", 1809, 40, 16, 1 / 2048, -15.687, -15.687, 15.687, "m/s2",
                 "Lateral acceleration, positive to the left"),
            _spn("LongitudinalAcceleration", 1810, 56, 8, 0.1, -12.5, -12.5, 12.5, "m/s2",
                 "Longitudinal acceleration, positive forward"),
        ), "Vehicle Dynamic Stability Control 2 (J1939-71), sent by the brake system controller (SA 0x0B)"),
    J1939Message(
        "HRW", 65134, 2, 0x0B, "Brakes", 0.020, (
            _spn("FrontAxleLeftWheelSpeed", 1592, 0, 16, 1 / 256, 0.0, 0.0, 250.996, "km/h",
                 "High resolution wheel speed, front axle, left"),
            _spn("FrontAxleRightWheelSpeed", 1593, 16, 16, 1 / 256, 0.0, 0.0, 250.996, "km/h",
                 "High resolution wheel speed, front axle, right"),
            _spn("RearAxleLeftWheelSpeed", 1594, 32, 16, 1 / 256, 0.0, 0.0, 250.996, "km/h",
                 "High resolution wheel speed, rear axle, left"),
            _spn("RearAxleRightWheelSpeed", 1595, 48, 16, 1 / 256, 0.0, 0.0, 250.996, "km/h",
                 "High resolution wheel speed, rear axle, right"),
        ), "High Resolution Wheel Speed (J1939-71), sent by the brake system controller"),
    J1939Message(
        "EBC1", 61441, 6, 0x0B, "Brakes", 0.010, (
            _spn("BrakePedalPosition", 521, 8, 8, 0.4, 0.0, 0.0, 100.0, "%",
                 "Brake pedal position, 0 released, 100 fully applied"),
        ), "Electronic Brake Controller 1 (J1939-71), sent by the brake system controller",
        "J1939-71 sends EBC1 every 100 ms; this project's trucks every 10 ms, as SPEC 8 gives the axle torques."),
    J1939Message(
        "EEC1", 61444, 3, 0x00, "Engine", 0.010, (
            _spn("ActualEnginePercentTorqueHighResolution", 4154, 4, 4, 0.125, 0.0, 0.0, 0.875, "%",
                 "Actual engine - percent torque, high resolution: the fraction to add to SPN 513 "
                 "(raw 8-15: not available, e.g. an engine that sends only SPN 513)"),
            _spn("ActualEnginePercentTorque", 513, 16, 8, 1.0, -125.0, -125.0, 125.0, "%",
                 "Actual engine - percent torque, of the engine reference torque (EC1 SPN 544)"),
        ), "Electronic Engine Controller 1 (J1939-71), sent by engine #1 (SA 0x00)",
        "J1939-71 sends EEC1 at an engine-speed dependent rate (at most 10 ms); this project's trucks at 10 ms "
        "(SPEC 8). The reference torque (EC1 SPN 544, a multi-packet message) is a parameter of the truck's CAN "
        "mapping, not read from the bus."),
    J1939Message(
        "ASC4", 65112, 6, 0x2F, "Suspension", 0.100, (
            _spn("BellowPressFrontAxleLeft", 1725, 0, 16, 0.1, 0.0, 0.0, 6425.5, "kPa",
                 "Bellow pressure, front axle, left"),
            _spn("BellowPressFrontAxleRight", 1726, 16, 16, 0.1, 0.0, 0.0, 6425.5, "kPa",
                 "Bellow pressure, front axle, right"),
            _spn("BellowPressRearAxleLeft", 1727, 32, 16, 0.1, 0.0, 0.0, 6425.5, "kPa",
                 "Bellow pressure, rear axle, left"),
            _spn("BellowPressRearAxleRight", 1728, 48, 16, 0.1, 0.0, 0.0, 6425.5, "kPa",
                 "Bellow pressure, rear axle, right"),
        ), "Air Suspension Control 4 (J1939-71), sent by the suspension controller (SA 0x2F)"),
    J1939Message(
        "AXACC", 0xFF10, 3, 0x90, "AxleAccelerometers", 0.001, (
            _spn("FrontAxleHeaveAccel", 0, 0, 16, 0.002, -64.0, -64.0, 64.51, "m/s2",
                 "Front axle vertical acceleration: mean of its two accelerometers (a_z_f)"),
            _spn("RearAxleHeaveAccel", 0, 16, 16, 0.002, -64.0, -64.0, 64.51, "m/s2",
                 "Rear axle vertical acceleration (a_z_r)"),
            _spn("FrontAxleRollAccel", 0, 32, 16, 0.005, -160.0, -160.0, 161.275, "rad/s2",
                 "Front axle roll acceleration: difference of its accelerometers / their spacing (a_phi_f)"),
            _spn("RearAxleRollAccel", 0, 48, 16, 0.005, -160.0, -160.0, 161.275, "rad/s2",
                 "Rear axle roll acceleration (a_phi_r)"),
        ), "Axle accelerometers of this project (not J1939): proprietary B (PDU2, PGN 0xFF10)",
        "Not a J1939 message: PGN 0xFF10 in the proprietary-B range, a source address the truck's network "
        "leaves free (0x90 by default). Resolutions 0.002 m/s2 and 0.005 rad/s2, below the accelerometers' "
        "noise (0.035 m/s2 heave, 0.017-0.039 rad/s2 roll); ranges +-64 m/s2 and +-160 rad/s2, twice what the "
        "road truck's axles reach on an ISO 8608 class C road (36 m/s2, 88 rad/s2). J1939-style offset binary. At 1 ms one 8-byte frame (about 130 bits) loads a 500 kbit/s bus (J1939-14) by 26 %."),
)

MESSAGE_BY_NAME = {message.name: message for message in MESSAGES}
