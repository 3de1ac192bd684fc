"""The byte form of a saved FMU state (fmi2SerializeFMUstate / fmi2DeSerializeFMUstate): data only.

Shipped inside both Python FMUs beside `fmu_slave_base.py`. The bytes carry numbers and
names, never code: decoding builds only plain values, numpy arrays, scalars and random
generators, enum members, and instances of classes looked up in an allow-list (classes
*defined* in the project's own modules, already imported; nothing is imported).

What runs during decoding, and nothing else: the JSON parser; `object.__new__(cls)` and
`object.__setattr__` for a project object (no `__init__`, `__post_init__`, `__setattr__`,
`__reduce__`, `__setstate__`, `__hash__`, `__eq__` or `__repr__` of a project class);
the enum/IntEnum lookup of a member by name or by value (`_member_map_` /
`_value2member_map_`, plain dicts); numpy constructors (`np.dtype`, `np.frombuffer`,
`reshape`, `copy`, `np.asfortranarray`, a bit generator of `BIT_GENERATORS` and its `state`
setter, `np.random.Generator`); and, for a dataclass whose fields are declared with
`truck_contract.parameter_fields` (each field's metadata has a "kind"), that module's
`field_errors` check, the one `__post_init__` of those classes would run. Nothing named by the
bytes runs: a name in the bytes only selects a class of the allow-list, an enum member or a
field to fill.

Since the checksum is no secret (anyone can recompute it), every value is checked after it:

- a payload of at most `MAX_PAYLOAD` bytes, nested at most `MAX_DEPTH` values deep;
- a dataclass has exactly its `dataclasses.fields` (no more, no fewer; a non-frozen dataclass
  with a `__post_init__` may also have attributes that follow the rule below, which its
  `__post_init__` sets), each of the type its annotation names where that is float, int,
  bool, str, None or a project class (an int where a float is expected is fine), and no
  `field_errors` message;
- another project object has only attributes that are not attributes of its class (no method,
  property, class variable: an instance could not shadow one) and no dunder names;
- dict keys and set members are only None, bool, int, float, str, bytes, tuples and frozensets
  of those, and enum members (whose hash and equality are the enum module's or int's);
- an array's shape is bounded by the payload's size, a generator's state is plain data.

Layout (integers big-endian):

    MAGIC            8 bytes  b"TCFSTATE"
    version          uint16   FORMAT_VERSION
    model length     uint16   n
    model            n bytes  the FMU class name, UTF-8 ("ContactForceEstimator", "TruckPlant")
    payload length   uint64   m
    SHA-256          32 bytes of everything before it (header) followed by the payload
    payload          m bytes  JSON (UTF-8, no NaN/Infinity literals, no duplicate keys)

The payload is the state value encoded as below. JSON scalars (null, true, false, integers,
strings, finite floats) stand for themselves; every other value is a JSON object whose "$"
names its kind; a JSON array only appears inside one:

    {"$": "float", "bits": "7ff8000000000000"}         a non-finite float (IEEE 754 bits, hex)
    {"$": "tuple", "items": [...]}
    {"$": "list", "id": n, "items": [...]}
    {"$": "dict", "id": n, "items": {"key": ...}}      all keys str
    {"$": "dict", "id": n, "pairs": [[key, value], ...]} other keys (int, tuple, enum ...)
    {"$": "set", "id": n, "items": [...]}  /  {"$": "frozenset", "items": [...]}
    {"$": "bytes", "hex": "..."}
    {"$": "ndarray", "id": n, "dtype": "<f8", "shape": [...], "data": "<base64, C order>",
     "fortran": false, "writeable": true}              numeric dtypes only (kinds b i u f c)
    {"$": "numpy", "dtype": "<f8", "hex": "..."}       a numpy scalar (np.float64 ...)
    {"$": "generator", "id": n, "bit_generator": "PCG64", "state": {...}}
                                                       numpy Generator: its bit_generator.state
    {"$": "enum", "class": "module.QualName", "name": "X"}    ("value": int for a Flag combination)
    {"$": "object", "class": "module.QualName", "id": n, "fields": {"name": ...}}
    {"$": "ref", "id": n}                              the same object as the one with "id": n

Mutable values carry an "id" so that an object reachable twice (the plant's truck description)
comes back as one object, as `copy.deepcopy` keeps it.

`encode_state` raises `StateFormatError` on a value it cannot write (a function, a class, a
foreign object ...); `decode_state` raises it, naming what is wrong, on bytes that are not such
a state: wrong magic, version or model, a size or checksum that does not match, a payload that
is not JSON or not of the grammar above, a class outside the allow-list. Both must run where the
FMU's own modules are in `sys.modules` (`fmu_slave_base.ModuleScope.active()`).
"""

from __future__ import annotations

import abc
import base64
import binascii
import dataclasses
import enum
import hashlib
import inspect
import json
import math
import re
import struct
import sys
import types
from typing import Any, Iterable

import numpy as np

MAGIC = b"TCFSTATE"
FORMAT_VERSION = 1
_FIXED = struct.Struct(">8sHH")     # magic, version, model length
_LENGTH = struct.Struct(">Q")       # payload length
_DIGEST_SIZE = hashlib.sha256().digest_size
_FLOAT_BITS = struct.Struct(">d")
_DTYPE = re.compile(r"^[<>|=][biufc][0-9]{1,2}$")
BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")
# The largest real state is about 32 KB (the plant's: its road profile, sensor table and truck
# description) and nests 13 JSON levels (7 values): 16 MB and 64 values leave a wide margin and
# bound what crafted bytes can make the decoder allocate or recurse through.
MAX_PAYLOAD = 16 * 2 ** 20
MAX_DEPTH = 64
_MAX_DIMENSIONS = 32
_SHOWN = 40  # characters of a key or name shown in a path (`_where`)


class StateFormatError(ValueError):
    """Bytes that are not a state of this FMU, or a state value that cannot be written."""


class RefusedState:
    """What `_fmu_state_from_bytes` gives the FMU's binary for bytes it refused: the reason, no state."""

    __slots__ = ("reason",)

    def __init__(self, reason: str) -> None:
        self.reason = reason

    def __repr__(self) -> str:
        return f"RefusedState({self.reason!r})"


# -- header -------------------------------------------------------------------------------------

def pack(model: str, payload: bytes) -> bytes:
    """The header for `model` and `payload`, then the payload."""
    name = model.encode("utf-8")
    head = _FIXED.pack(MAGIC, FORMAT_VERSION, len(name)) + name + _LENGTH.pack(len(payload))
    return head + hashlib.sha256(head + payload).digest() + payload


def unpack(data: bytes, model: str) -> bytes:
    """The payload of `data`, a state of `model` in this format; else StateFormatError (why)."""
    data = bytes(data)
    if 0 < len(data) < len(MAGIC) and MAGIC.startswith(data):
        raise StateFormatError(f"truncated: {len(data)} bytes, shorter than the state header")
    if data[:len(MAGIC)] != MAGIC:
        raise StateFormatError(f"not a state of this FMU: the bytes do not start with the {model} state header "
                               f"({MAGIC!r}); got {len(data)} bytes starting {data[:8]!r}")
    if len(data) < _FIXED.size:
        raise StateFormatError(f"truncated: {len(data)} bytes, shorter than the state header")
    _, version, name_length = _FIXED.unpack_from(data)
    if version != FORMAT_VERSION:
        raise StateFormatError(f"state format version {version}; this FMU reads version {FORMAT_VERSION} only")
    offset = _FIXED.size
    fixed_end = offset + name_length + _LENGTH.size + _DIGEST_SIZE
    if len(data) < fixed_end:
        raise StateFormatError(f"truncated: {len(data)} bytes, shorter than the state header ({fixed_end} bytes)")
    try:
        name = data[offset:offset + name_length].decode("utf-8")
    except UnicodeDecodeError:
        name = repr(data[offset:offset + name_length])
    if name != model:
        shown = name if name.isprintable() and name else repr(name)
        raise StateFormatError(f"a state of a {shown} FMU, not of a {model} FMU")
    offset += name_length
    (length,) = _LENGTH.unpack_from(data, offset)
    offset += _LENGTH.size
    digest = data[offset:offset + _DIGEST_SIZE]
    if length != len(data) - fixed_end:
        raise StateFormatError(f"size does not match: the header announces {length} bytes of state, "
                               f"{len(data) - fixed_end} follow (truncated or extended)")
    if length > MAX_PAYLOAD:  # refused before the payload is hashed or copied
        raise StateFormatError(f"the state is {length} bytes, more than this FMU reads ({MAX_PAYLOAD} bytes; "
                               "its real states are tens of kilobytes)")
    view = memoryview(data)
    checksum = hashlib.sha256(view[:offset])
    checksum.update(view[fixed_end:])
    if checksum.digest() != digest:
        raise StateFormatError("checksum does not match: the bytes were changed after fmi2SerializeFMUstate "
                               "(SHA-256 of header and payload)")
    payload = data[fixed_end:]
    return payload


# -- paths ------------------------------------------------------------------------------------
# Where a value is, carried as a tuple of short items and written out only in a message: a
# path string built at each level would copy every key of the levels above (quadratic memory).

def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= _SHOWN else text[:_SHOWN - 3] + "..."


def _item(step: Any) -> str:
    kind, *rest = step
    if kind == "[]":
        return f"[{_short(rest[0])}]"
    if kind == ".":
        name = rest[0]
        return f".{name if isinstance(name, str) and len(name) <= _SHOWN else _short(name)}"
    if kind == "key":
        return f" key {_short(rest[0])}" if rest else " key"
    return kind  # "{}", ".bit_generator.state", ".state"


def _where(path: tuple) -> str:
    """"state['a'][1].b" for the path ((\"[]\", 'a'), (\"[]\", 1), (\".\", 'b')), long ones elided."""
    steps = list(path)
    if len(steps) > 16:
        return "state" + "".join(map(_item, steps[:6])) + f"...({len(steps) - 14} more)..." + \
            "".join(map(_item, steps[-8:]))
    return "state" + "".join(map(_item, steps))


# -- encoding -----------------------------------------------------------------------------------

def _class_name(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def _plain_float(value: float) -> Any:
    if math.isfinite(value):
        return value
    return {"$": "float", "bits": _FLOAT_BITS.pack(value).hex()}


def _numeric_dtype(dtype: np.dtype, path: tuple) -> str:
    text = dtype.str
    if dtype.fields is not None or dtype.subdtype is not None or not _DTYPE.match(text):
        raise StateFormatError(f"{_where(path)}: numpy dtype {dtype} cannot be saved (numbers only)")
    return text


def _fields(value: object) -> dict[str, Any]:
    fields = dict(vars(value)) if hasattr(value, "__dict__") else {}
    for klass in type(value).__mro__:
        slots = klass.__dict__.get("__slots__", ())
        for name in ((slots,) if isinstance(slots, str) else slots):
            if name in ("__dict__", "__weakref__"):
                continue
            if name.startswith("__") and not name.endswith("__"):
                name = f"_{klass.__name__.lstrip('_')}{name}"
            if hasattr(value, name):
                fields.setdefault(name, getattr(value, name))
    return fields


class _Encoder:
    def __init__(self, packages: Iterable[str]) -> None:
        self.packages = tuple(packages)
        self.ids: dict[int, int] = {}
        self.keep: list[object] = []  # the objects numbered: alive, so no id() is reused

    def numbered(self, value: object) -> dict | None:
        """{"$": "ref"} if `value` was met before; else numbers it and returns None."""
        n = self.ids.get(id(value))
        if n is not None:
            return {"$": "ref", "id": n}
        self.ids[id(value)] = len(self.ids)
        self.keep.append(value)
        return None

    def project_class(self, cls: type, path: tuple) -> str:
        if cls.__module__.split(".")[0] not in self.packages or "<locals>" in cls.__qualname__:
            raise StateFormatError(f"{_where(path)}: a {_class_name(cls)} cannot be saved (only the project's own "
                                   f"classes, of the packages {', '.join(self.packages)})")
        try:
            found = resolve_class(_class_name(cls), self.packages)
        except StateFormatError as exc:
            raise StateFormatError(f"{_where(path)}: {exc}") from None
        if found is not cls:
            raise StateFormatError(f"{_where(path)}: {_class_name(cls)} is not the class of that name in the "
                                   "FMU's modules")
        return _class_name(cls)

    def encode(self, value: Any, path: tuple) -> Any:
        kind = type(value)
        if value is None or kind is bool or kind is int or kind is str:
            return value
        if kind is float:
            return _plain_float(value)
        if isinstance(value, enum.Enum):
            name = self.project_class(kind, path)
            member = kind._member_map_.get(value.name) if isinstance(value.name, str) else None
            if member is value:
                return {"$": "enum", "class": name, "name": value.name}
            if isinstance(value, enum.Flag) and isinstance(value.value, int):
                return {"$": "enum", "class": name, "value": int(value.value)}
            raise StateFormatError(f"{_where(path)}: enum value {value!r} cannot be saved")
        if isinstance(value, np.generic):
            if kind.__module__ != "numpy":
                raise StateFormatError(f"{_where(path)}: a {_class_name(kind)} cannot be saved")
            return {"$": "numpy", "dtype": _numeric_dtype(value.dtype, path), "hex": value.tobytes().hex()}
        if kind is tuple:
            return {"$": "tuple", "items": [self.encode(v, path + (("[]", i),)) for i, v in enumerate(value)]}
        if kind is frozenset:
            return {"$": "frozenset", "items": [self.encode(v, path + (("{}",),)) for v in value]}
        if kind is bytes:
            return {"$": "bytes", "hex": value.hex()}
        if kind in (list, dict, set, np.ndarray, np.random.Generator):
            ref = self.numbered(value)
            if ref is not None:
                return ref
            n = self.ids[id(value)]
            if kind is list:
                return {"$": "list", "id": n,
                        "items": [self.encode(v, path + (("[]", i),)) for i, v in enumerate(value)]}
            if kind is set:
                return {"$": "set", "id": n, "items": [self.encode(v, path + (("{}",),)) for v in value]}
            if kind is dict:
                if all(type(k) is str for k in value):
                    return {"$": "dict", "id": n,
                            "items": {k: self.encode(v, path + (("[]", k),)) for k, v in value.items()}}
                return {"$": "dict", "id": n, "pairs": [[self.encode(k, path + (("key", k),)),
                                                         self.encode(v, path + (("[]", k),))]
                                                        for k, v in value.items()]}
            if kind is np.ndarray:
                dtype = _numeric_dtype(value.dtype, path)
                return {"$": "ndarray", "id": n, "dtype": dtype, "shape": list(value.shape),
                        "data": base64.b64encode(np.ascontiguousarray(value).tobytes()).decode("ascii"),
                        "fortran": bool(value.flags.f_contiguous and not value.flags.c_contiguous and value.ndim > 1),
                        "writeable": bool(value.flags.writeable)}
            bit_generator = value.bit_generator
            name = type(bit_generator).__name__
            if name not in BIT_GENERATORS or type(bit_generator) is not getattr(np.random, name):
                raise StateFormatError(f"{_where(path)}: a generator with bit generator "
                                       f"{_class_name(type(bit_generator))} cannot be saved")
            return {"$": "generator", "id": n, "bit_generator": name,
                    "state": self.encode(bit_generator.state, path + ((".bit_generator.state",),))}
        if isinstance(value, (type, types.FunctionType, types.BuiltinFunctionType, types.MethodType,
                              types.ModuleType)) or callable(value) and not hasattr(value, "__dict__"):
            raise StateFormatError(f"{_where(path)}: {value!r} is code, not data: it cannot be saved")
        if kind.__new__ is not object.__new__ or not (hasattr(value, "__dict__") or hasattr(kind, "__slots__")):
            raise StateFormatError(f"{_where(path)}: a {_class_name(kind)} cannot be saved (not a plain object)")
        name = self.project_class(kind, path)
        ref = self.numbered(value)
        if ref is not None:
            return ref
        n = self.ids[id(value)]
        fields = _fields(value)
        if not all(type(k) is str for k in fields):
            raise StateFormatError(f"{_where(path)}: a {name} with attribute names that are not str cannot be saved")
        return {"$": "object", "class": name, "id": n,
                "fields": {k: self.encode(v, path + ((".", k),)) for k, v in fields.items()}}


def encode_state(state: Any, model: str, packages: Iterable[str]) -> bytes:
    """The bytes of `state` (a value of the grammar above) for the FMU class `model`."""
    try:
        tree = _Encoder(packages).encode(state, ())
    except RecursionError:
        raise StateFormatError("the state is nested too deeply to be saved") from None
    payload = json.dumps(tree, allow_nan=False, separators=(",", ":"), ensure_ascii=False).encode("utf-8")
    if len(payload) > MAX_PAYLOAD:  # decode_state would refuse it
        raise StateFormatError(f"the state is {len(payload)} bytes, more than a state may be ({MAX_PAYLOAD} bytes)")
    return pack(model, payload)


# -- decoding -----------------------------------------------------------------------------------

def resolve_class(name: str, packages: Iterable[str]) -> type:
    """The class `name` ("module.QualName") defined in an imported module of `packages`.

    Only `sys.modules` is looked at (nothing is imported), through the modules' and classes'
    `__dict__` (no attribute lookup that could run code); the class must be defined in that
    module (its __module__ and __qualname__ are `name`): a function, or a class that a
    project module imported from elsewhere (subprocess.Popen ...), is refused.
    """
    packages = tuple(packages)
    if not isinstance(name, str) or not name or name.split(".")[0] not in packages:
        raise StateFormatError(f"class {_short(name)} is not allowed in a state: only classes of the packages "
                               f"{', '.join(packages)}")
    parts = name.split(".")
    for split in range(len(parts) - 1, 0, -1):
        module = sys.modules.get(".".join(parts[:split]))
        if module is None:
            continue
        found: Any = module
        for part in parts[split:]:
            namespace = found.__dict__ if isinstance(found, (types.ModuleType, type)) else {}
            found = namespace.get(part)
            if found is None:
                break
        if isinstance(found, type) and _class_name(found) == name:
            return found
        break
    raise StateFormatError(f"class {_short(name)} is not allowed in a state: no such class defined in the "
                           "FMU's modules")


_STRUCTURE: dict[str, frozenset[str]] = {
    "float": frozenset({"$", "bits"}), "tuple": frozenset({"$", "items"}),
    "list": frozenset({"$", "id", "items"}), "set": frozenset({"$", "id", "items"}),
    "frozenset": frozenset({"$", "items"}), "bytes": frozenset({"$", "hex"}),
    "ndarray": frozenset({"$", "id", "dtype", "shape", "data", "fortran", "writeable"}),
    "numpy": frozenset({"$", "dtype", "hex"}),
    "generator": frozenset({"$", "id", "bit_generator", "state"}),
    "object": frozenset({"$", "class", "id", "fields"}), "ref": frozenset({"$", "id"}),
}
_PRIMITIVES = {"float": float, "int": int, "bool": bool, "str": str, "None": type(None), "NoneType": type(None)}
_ABSENT = object()


def _static(cls: type, name: str) -> Any:
    """`name` on the class `cls` or a base, without running a descriptor (`_ABSENT` if none)."""
    return inspect.getattr_static(cls, name, _ABSENT)


def _has_type(value: Any, expected: type) -> bool:
    """`value` fits a field annotated `expected`, judged by type(value).__mro__ (no __class__ or
    __instancecheck__ runs); an int fits a float, a bool fits neither an int nor a float."""
    kind = type(value)
    if kind is bool or kind is np.bool_:
        return expected is bool
    if expected is float:
        return float in kind.__mro__ or int in kind.__mro__ or np.number in kind.__mro__ \
            and np.complexfloating not in kind.__mro__
    if expected is int:
        return int in kind.__mro__ or np.integer in kind.__mro__
    if expected is type(None):
        return value is None
    return expected in kind.__mro__


class _Decoder:
    def __init__(self, packages: Iterable[str]) -> None:
        self.packages = tuple(packages)
        self.objects: dict[int, object] = {}
        self.annotations: dict[tuple[type, str], tuple[type, ...] | None] = {}

    def fail(self, path: tuple, what: str):
        raise StateFormatError(f"not the expected structure at {_where(path)}: {what}")

    def register(self, node: dict, value: object, path: tuple) -> None:
        n = node["id"]
        if type(n) is not int or n in self.objects:
            self.fail(path, f"object number {_short(n)} is not new")
        self.objects[n] = value

    def items(self, node: dict, path: tuple) -> list:
        items = node["items"]
        if type(items) is not list:
            self.fail(path, "'items' is not a list")
        return items

    def hexbytes(self, text: Any, path: tuple) -> bytes:
        if type(text) is not str:
            self.fail(path, "hex digits expected")
        try:
            return bytes.fromhex(text)
        except ValueError:
            self.fail(path, "hex digits expected")

    def dtype(self, text: Any, path: tuple) -> np.dtype:
        if type(text) is not str or not _DTYPE.match(text):
            self.fail(path, f"dtype {_short(text)} is not a numeric numpy dtype")
        try:
            return np.dtype(text)
        except TypeError:
            self.fail(path, f"dtype {_short(text)} is not a numeric numpy dtype")

    def decode(self, node: Any, path: tuple) -> Any:
        if len(path) > MAX_DEPTH:
            self.fail(path[:8], f"nested too deeply: values more than {MAX_DEPTH} deep")
        kind = type(node)
        if node is None or kind in (bool, int, str, float):
            return node
        if kind is not dict:
            self.fail(path, f"a JSON {kind.__name__} outside a tagged value")
        tag = node.get("$")
        if tag == "dict":
            keys = set(node)
            if keys != {"$", "id", "items"} and keys != {"$", "id", "pairs"}:
                self.fail(path, f"a dict with the keys {_short(sorted(keys))}")
        elif tag == "enum":
            keys = set(node)
            if keys != {"$", "class", "name"} and keys != {"$", "class", "value"}:
                self.fail(path, f"an enum with the keys {_short(sorted(keys))}")
        elif type(tag) is not str or tag not in _STRUCTURE:
            self.fail(path, f"unknown kind {_short(tag)}")
        elif set(node) != _STRUCTURE[tag]:
            self.fail(path, f"a {tag} with the keys {_short(sorted(node))} (expected {sorted(_STRUCTURE[tag])})")
        return getattr(self, f"_{tag}")(node, path)

    def _ref(self, node, path):
        n = node["id"]
        if type(n) is not int or n not in self.objects:
            self.fail(path, f"a reference to object {_short(n)}, not decoded before it")
        return self.objects[n]

    def _float(self, node, path):
        bits = self.hexbytes(node["bits"], path)
        if len(bits) != _FLOAT_BITS.size:
            self.fail(path, "a float of 8 bytes expected")
        (value,) = _FLOAT_BITS.unpack(bits)
        if math.isfinite(value):
            self.fail(path, "a finite float written as bits")
        return value

    def _tuple(self, node, path):
        return tuple(self.decode(v, path + (("[]", i),)) for i, v in enumerate(self.items(node, path)))

    def _list(self, node, path):
        value: list = []
        self.register(node, value, path)
        value.extend(self.decode(v, path + (("[]", i),)) for i, v in enumerate(self.items(node, path)))
        return value

    def _plain_key(self, value: Any) -> bool:
        """A dict key or set member whose hash and equality are Python's or the enum module's:
        None, bool, int, float, str, bytes, tuples and frozensets of those, enum members."""
        kind = type(value)
        if value is None or kind in (bool, int, float, str, bytes):
            return True
        if kind is tuple or kind is frozenset:
            return all(self._plain_key(v) for v in value)
        if enum.Enum in kind.__mro__:  # only `_enum` builds members: real ones of an allow-listed enum
            return not any("__hash__" in klass.__dict__ or "__eq__" in klass.__dict__ for klass in kind.__mro__
                           if klass.__module__.split(".")[0] in self.packages)
        return False

    def key(self, value: Any, path: tuple) -> Any:
        if not self._plain_key(value):
            self.fail(path, f"a {type(value).__name__} as a dict key or set member (only None, bool, int, "
                            "float, str, bytes, tuples and frozensets of those, and enum members)")
        return value

    def _set(self, node, path):
        value: set = set()
        self.register(node, value, path)
        step = path + (("{}",),)
        value.update(self.key(self.decode(v, step), step) for v in self.items(node, path))
        return value

    def _frozenset(self, node, path):
        step = path + (("{}",),)
        return frozenset(self.key(self.decode(v, step), step) for v in self.items(node, path))

    def _bytes(self, node, path):
        return self.hexbytes(node["hex"], path)

    def _dict(self, node, path):
        value: dict = {}
        self.register(node, value, path)
        if "items" in node:
            items = node["items"]
            if type(items) is not dict:
                self.fail(path, "'items' is not a JSON object")
            for k, v in items.items():
                value[k] = self.decode(v, path + (("[]", k),))
        else:
            pairs = node["pairs"]
            if type(pairs) is not list:
                self.fail(path, "'pairs' is not a list")
            for pair in pairs:
                if type(pair) is not list or len(pair) != 2:
                    self.fail(path, "a pair is not [key, value]")
                step = path + (("key",),)
                key = self.key(self.decode(pair[0], step), step)
                value[key] = self.decode(pair[1], path + (("[]", key),))
        return value

    def _ndarray(self, node, path):
        dtype = self.dtype(node["dtype"], path)
        shape = node["shape"]
        # every dimension, and the product of the non-zero ones, at most the payload's size: an
        # array of more elements could not have its data in the payload (an empty one of shape
        # [0, 2**62] neither: numpy refuses such a shape)
        if type(shape) is not list or len(shape) > _MAX_DIMENSIONS \
                or not all(type(s) is int and 0 <= s <= MAX_PAYLOAD for s in shape) \
                or math.prod(s for s in shape if s) > MAX_PAYLOAD:
            self.fail(path, f"shape {_short(shape)} (at most {_MAX_DIMENSIONS} dimensions of at most "
                            f"{MAX_PAYLOAD} elements in all)")
        if type(node["data"]) is not str or type(node["fortran"]) is not bool or type(node["writeable"]) is not bool:
            self.fail(path, "data, fortran or writeable of the wrong type")
        try:
            data = base64.b64decode(node["data"], validate=True)
        except (binascii.Error, ValueError):
            self.fail(path, "data is not base64")
        if len(data) != math.prod(shape) * dtype.itemsize:
            self.fail(path, f"{len(data)} bytes of data for shape {shape} and dtype {dtype}")
        if dtype.kind == "b" and data.translate(None, b"\x00\x01"):
            self.fail(path, "bool data other than bytes 0 and 1")
        try:
            value = np.frombuffer(data, dtype=dtype).reshape(shape).copy()
            if node["fortran"]:
                value = np.asfortranarray(value)
            value.flags.writeable = node["writeable"]
        except (ValueError, TypeError, MemoryError) as exc:
            self.fail(path, f"an array of shape {shape} and dtype {dtype}: {_short(str(exc))}")
        self.register(node, value, path)
        return value

    def _numpy(self, node, path):
        dtype = self.dtype(node["dtype"], path)
        data = self.hexbytes(node["hex"], path)
        if len(data) != dtype.itemsize:
            self.fail(path, f"{len(data)} bytes for a numpy {dtype} scalar")
        if dtype.kind == "b" and data not in (b"\x00", b"\x01"):
            self.fail(path, f"a numpy bool of byte {data[0]}")
        return np.frombuffer(data, dtype=dtype)[0]

    def _plain_generator_state(self, value: Any) -> bool:
        """What a bit generator's `state` holds: dicts of str keys, str, int and integer arrays."""
        kind = type(value)
        if kind is dict:
            return all(type(k) is str and self._plain_generator_state(v) for k, v in value.items())
        if kind is np.ndarray:
            return value.dtype.kind in "iu"
        return kind is int or kind is str

    def _generator(self, node, path):
        name = node["bit_generator"]
        if type(name) is not str or name not in BIT_GENERATORS:
            self.fail(path, f"bit generator {_short(name)} (allowed: {', '.join(BIT_GENERATORS)})")
        placeholder = object()
        self.register(node, placeholder, path)
        state = self.decode(node["state"], path + ((".state",),))
        if type(state) is not dict or state.get("bit_generator") != name or not self._plain_generator_state(state):
            self.fail(path, f"not a state of a {name} bit generator")
        bit_generator = getattr(np.random, name)()
        try:
            bit_generator.state = state
        except Exception as exc:
            self.fail(path, f"not a state of a {name} bit generator ({_short(str(exc))})")
        value = np.random.Generator(bit_generator)
        self.objects[node["id"]] = value
        return value

    def _enum(self, node, path):
        cls = resolve_class(node["class"], self.packages)
        if enum.Enum not in cls.__mro__:
            self.fail(path, f"{node['class']} is not an enumeration")
        if "name" in node:
            member = cls._member_map_.get(node["name"]) if type(node["name"]) is str else None
            if member is None:
                self.fail(path, f"{node['class']} has no member {_short(node['name'])}")
            return member
        value = node["value"]
        if enum.Flag not in cls.__mro__ or type(value) is not int:
            self.fail(path, f"{node['class']} by value {_short(value)}")
        member = cls._value2member_map_.get(value)
        if member is None and _static(cls, "_missing_") is _static(enum.Flag, "_missing_"):
            try:  # a combination of flags: the enum module's Flag._missing_, no project code
                member = cls(value)
            except ValueError:
                member = None
        if member is None:
            self.fail(path, f"{node['class']} has no value {_short(value)}")
        return member

    def _object(self, node, path):
        cls = resolve_class(node["class"], self.packages)
        if type(cls) not in (type, abc.ABCMeta) or issubclass(cls, (enum.Enum, BaseException)) \
                or cls.__new__ is not object.__new__:
            self.fail(path, f"{node['class']} is not a plain class")
        fields = node["fields"]
        if type(fields) is not dict:
            self.fail(path, "'fields' is not a JSON object")
        declared = self.field_names(cls, fields, path)
        value = object.__new__(cls)
        self.register(node, value, path)
        decoded = {}
        for name, field in fields.items():
            decoded[name] = self.decode(field, path + ((".", name),))
            try:
                object.__setattr__(value, name, decoded[name])
            except (AttributeError, TypeError) as exc:
                self.fail(path, f"field {_short(name)} of {node['class']}: {_short(str(exc))}")
        if declared is not None:
            self.check_dataclass(cls, value, declared, decoded, path)
        return value

    def field_names(self, cls: type, fields: dict, path: tuple) -> tuple | None:
        """Refuses names an instance of `cls` cannot have; the dataclass fields of `cls` (or None)."""
        for name in fields:
            if not name.isidentifier() or name.startswith("__"):
                self.fail(path, f"field name {_short(name)}")
        if not isinstance(_static(cls, "__dataclass_fields__"), dict):
            extras = list(fields)
            declared = None
        else:
            declared = dataclasses.fields(cls)
            names = {f.name for f in declared}
            missing = [name for name in names if name not in fields]
            if missing:
                self.fail(path, f"{_class_name(cls)} without its field(s) {_short(sorted(missing))}")
            extras = [name for name in fields if name not in names]
            # a frozen dataclass, or one without __post_init__, has only its fields
            if extras and (cls.__dataclass_params__.frozen or _static(cls, "__post_init__") is _ABSENT):
                self.fail(path, f"field(s) {_short(sorted(extras))}: not fields of the dataclass {_class_name(cls)}")
        for name in extras:
            found = _static(cls, name)
            if found is not _ABSENT and not isinstance(found, types.MemberDescriptorType):  # a __slots__ member
                self.fail(path, f"field {_short(name)} is an attribute of the class {_class_name(cls)} (a method, "
                                "property, class variable or descriptor), not of an instance")
        return declared

    def field_types(self, cls: type, f: dataclasses.Field) -> tuple[type, ...] | None:
        """The types that the annotation of field `f` names, if all are float, int, bool, str, None or
        project classes (read from the module's namespace, nothing evaluated); else None (unchecked)."""
        key = (cls, f.name)
        if key not in self.annotations:
            names = f.type.split("|") if isinstance(f.type, str) else [f.type]
            namespace = getattr(sys.modules.get(cls.__module__), "__dict__", {})
            found: list[type] | None = []
            for name in names:
                if isinstance(name, str):
                    name = name.strip()
                    kind = _PRIMITIVES.get(name) or namespace.get(name)
                else:
                    kind = type(None) if name is None else name
                if isinstance(kind, type) and (kind in _PRIMITIVES.values()
                                               or kind.__module__.split(".")[0] in self.packages):
                    found.append(kind)
                else:
                    found = None
                    break
            self.annotations[key] = tuple(found) if found else None
        return self.annotations[key]

    def check_dataclass(self, cls: type, value: object, declared: tuple, decoded: dict, path: tuple) -> None:
        """The types of the fields' values, then the project's `field_errors` where declared."""
        for f in declared:
            expected = self.field_types(cls, f)
            if expected is not None and not any(_has_type(decoded[f.name], kind) for kind in expected):
                shown = " | ".join("None" if kind is type(None) else kind.__name__ for kind in expected)
                self.fail(path + ((".", f.name),), f"a {type(decoded[f.name]).__name__} where the field of "
                                                   f"{_class_name(cls)} is a {shown}")
        if not declared or not all("kind" in f.metadata for f in declared):
            return
        for f in declared:  # field_errors reads primitives only
            if type(decoded[f.name]) not in (type(None), bool, int, float, str):
                self.fail(path + ((".", f.name),), f"a {type(decoded[f.name]).__name__} for the parameter "
                                                   f"{f.name!r} of {_class_name(cls)}")
        checks = sys.modules.get("truck_contract.parameter_fields")
        field_errors = getattr(checks, "__dict__", {}).get("field_errors")
        if not callable(field_errors):
            self.fail(path, f"{_class_name(cls)} cannot be checked: truck_contract.parameter_fields not loaded")
        try:
            errors = field_errors(value)
        except Exception as exc:
            self.fail(path, f"{_class_name(cls)} cannot be checked: {type(exc).__name__}: {_short(str(exc))}")
        if errors:
            self.fail(path, f"a {_class_name(cls)} out of its admissible values: {'; '.join(errors)}")


def decode_state(data: bytes, model: str, packages: Iterable[str]) -> Any:
    """The state value in `data` (bytes of `encode_state` for `model`); else StateFormatError (why).

    Runs only what the module docstring lists: nothing the bytes name, and every value is
    checked after the checksum (which is no secret)."""
    payload = unpack(data, model)

    def no_constant(name):
        raise StateFormatError(f"the payload is not valid JSON: {name} is not a number")

    def no_duplicates(pairs):
        keys = [k for k, _ in pairs]
        if len(set(keys)) != len(keys):
            raise StateFormatError("the payload is not valid JSON for a state: a key appears twice in an object")
        return dict(pairs)

    try:
        tree = json.loads(payload.decode("utf-8"), parse_constant=no_constant, object_pairs_hook=no_duplicates)
    except StateFormatError:
        raise
    except RecursionError:
        raise StateFormatError(f"the payload is nested too deeply (more than {MAX_DEPTH} values)") from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise StateFormatError(f"the payload is not valid JSON: {_short(str(exc))}") from None
    try:
        return _Decoder(packages).decode(tree, ())
    except RecursionError:
        raise StateFormatError(f"the payload is nested too deeply (more than {MAX_DEPTH} values)") from None
