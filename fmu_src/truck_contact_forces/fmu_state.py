"""The estimator FMUs' saved state as bytes: one format for the Python and the native FMU. No FMI.

What `fmi2SerializeFMUstate` writes for ContactForceEstimator and ContactForceEstimatorNative
alike, so that a state saved by one restores in the other (docs/method.md section 6.3). After the
FMU binary's own 8 bytes (b"TGSTATE" and the FMI state machine's state, one bit of a byte), the
state is plain float64 values with a header and a checksum, little-endian:

    MAGIC        8 bytes   b"TCFFLAT1"
    version      uint32    VERSION
    count        uint32    the number of values that follow (`value_count()`)
    layout       uint64    `layout_hash()`: FNV-1a of the names of the FMU variables and state entries
    values       count float64, in the order of `slots()`:
                   time [s], every variable by value reference (Integer and Boolean as numbers),
                   dirty, core_ready (0 or 1), committed_status, committed_bad_inputs (a bit per input),
                   the estimator's state (`ContactForceEstimator.get_state`: taken, t_last, the state
                   vector after the last sample and before it, `estimator.EstimatorState`)
    checksum     uint64    FNV-1a of everything from MAGIC to the last value

The checksum guards against accidents only; what the values say is checked when they are restored
(parameters in range, no NaN, flags 0 or 1). The layout hash changes with any variable or state
entry, so bytes of another build are refused by name rather than read wrong.
"""

from __future__ import annotations

import math
import struct
from functools import lru_cache

from truck_contract.state_vector import slots as state_slots

from .estimator import EstimatorState
from .interface import estimator_variables

MAGIC = b"TCFFLAT1"
VERSION = 1
_HEADER = struct.Struct("<8sIIQ")
_CHECKSUM = struct.Struct("<Q")
FLAGS = ("dirty", "core_ready", "committed_status", "committed_bad_inputs")


class StateBytesError(ValueError):
    """Bytes that are not a state of the estimator FMUs, with the reason."""


def fnv1a(data: bytes) -> int:
    """The 64-bit FNV-1a hash of `data`."""
    value = 0xCBF29CE484222325
    for byte in data:
        value = ((value ^ byte) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return value


@lru_cache(maxsize=1)
def slots() -> tuple[str, ...]:
    """The name of each value of the state, in order."""
    names = ["time"] + [f"value[{v.name}]" for v in estimator_variables()] + list(FLAGS) + ["taken", "t_last"]
    vector = [name for name, _ in state_slots(EstimatorState(), "x")]
    return tuple(names + vector + ["before" + name[1:] for name in vector])


def value_count() -> int:
    return len(slots())


@lru_cache(maxsize=1)
def layout_hash() -> int:
    return fnv1a("\n".join(slots()).encode())


def pack(values) -> bytes:
    """The bytes of a state (`value_count()` floats, order of `slots()`), after the FMU binary's header."""
    if len(values) != value_count():
        raise StateBytesError(f"{len(values)} values, a state has {value_count()}")
    body = _HEADER.pack(MAGIC, VERSION, len(values), layout_hash()) + struct.pack(f"<{len(values)}d", *values)
    return body + _CHECKSUM.pack(fnv1a(body))


def unpack(data: bytes) -> list[float]:
    """The values of the bytes `pack` wrote; StateBytesError, with the reason, for any other bytes."""
    data = bytes(data)
    if len(data) < _HEADER.size + _CHECKSUM.size:
        raise StateBytesError(f"truncated: {len(data)} bytes, shorter than a state's header")
    magic, version, count, layout = _HEADER.unpack_from(data)
    if magic != MAGIC:
        raise StateBytesError(f"not a state of the estimator FMUs: the bytes start {magic!r}, not {MAGIC!r}")
    if version != VERSION:
        raise StateBytesError(f"state format version {version}; this FMU reads version {VERSION}")
    if layout != layout_hash() or count != value_count():
        raise StateBytesError(f"a state of another build of the estimator (layout {layout:016x} of {count} values; "
                              f"this FMU's is {layout_hash():016x} of {value_count()})")
    size = _HEADER.size + 8 * count + _CHECKSUM.size
    if len(data) != size:
        raise StateBytesError(f"{len(data)} bytes, a state has {size} (truncated or extended)")
    (checksum,) = _CHECKSUM.unpack_from(data, size - _CHECKSUM.size)
    if fnv1a(data[:size - _CHECKSUM.size]) != checksum:
        raise StateBytesError("checksum does not match: the bytes were changed after fmi2SerializeFMUstate")
    values = list(struct.unpack_from(f"<{count}d", data, _HEADER.size))
    if not all(map(math.isfinite, values)):
        raise StateBytesError("a value that is not finite")
    return values
