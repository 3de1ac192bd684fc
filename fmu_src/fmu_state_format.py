"""The byte form of a saved FMU state (fmi2SerializeFMUstate / fmi2DeSerializeFMUstate): data only.

Shipped inside both Python FMUs beside `fmu_slave_base.py`. The bytes carry numbers and
names, never code: decoding builds only plain values, numpy arrays, scalars and random
generators, and instances of classes looked up in an allow-list (classes *defined* in the
project's own modules, already imported), created with `object.__new__` and filled with
`object.__setattr__`: no `__init__`, `__reduce__`, `__setstate__` or anything else named by
the bytes runs.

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

import base64
import binascii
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


class StateFormatError(ValueError):
    """Bytes that are not a state of this FMU, or a state value that cannot be written."""


class RefusedState:
    """What `_fmu_state_from_bytes` gives pythonfmu for bytes it refused: the reason, no state."""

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
    payload = data[fixed_end:]
    if length != len(payload):
        raise StateFormatError(f"size does not match: the header announces {length} bytes of state, "
                               f"{len(payload)} follow (truncated or extended)")
    if hashlib.sha256(data[:offset] + payload).digest() != digest:
        raise StateFormatError("checksum does not match: the bytes were changed after fmi2SerializeFMUstate "
                               "(SHA-256 of header and payload)")
    return payload


# -- encoding -----------------------------------------------------------------------------------

def _class_name(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def _plain_float(value: float) -> Any:
    if math.isfinite(value):
        return value
    return {"$": "float", "bits": _FLOAT_BITS.pack(value).hex()}


def _numeric_dtype(dtype: np.dtype, where: str) -> str:
    text = dtype.str
    if dtype.fields is not None or dtype.subdtype is not None or not _DTYPE.match(text):
        raise StateFormatError(f"{where}: numpy dtype {dtype} cannot be saved (numbers only)")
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

    def project_class(self, cls: type, where: str) -> str:
        if cls.__module__.split(".")[0] not in self.packages or "<locals>" in cls.__qualname__:
            raise StateFormatError(f"{where}: a {_class_name(cls)} cannot be saved (only the project's own "
                                   f"classes, of the packages {', '.join(self.packages)})")
        try:
            found = resolve_class(_class_name(cls), self.packages)
        except StateFormatError as exc:
            raise StateFormatError(f"{where}: {exc}") from None
        if found is not cls:
            raise StateFormatError(f"{where}: {_class_name(cls)} is not the class of that name in the FMU's modules")
        return _class_name(cls)

    def encode(self, value: Any, where: str) -> Any:
        kind = type(value)
        if value is None or kind is bool or kind is int or kind is str:
            return value
        if kind is float:
            return _plain_float(value)
        if isinstance(value, enum.Enum):
            name = self.project_class(kind, where)
            member = kind._member_map_.get(value.name) if isinstance(value.name, str) else None
            if member is value:
                return {"$": "enum", "class": name, "name": value.name}
            if isinstance(value, enum.Flag) and isinstance(value.value, int):
                return {"$": "enum", "class": name, "value": int(value.value)}
            raise StateFormatError(f"{where}: enum value {value!r} cannot be saved")
        if isinstance(value, np.generic):
            if kind.__module__ != "numpy":
                raise StateFormatError(f"{where}: a {_class_name(kind)} cannot be saved")
            return {"$": "numpy", "dtype": _numeric_dtype(value.dtype, where), "hex": value.tobytes().hex()}
        if kind is tuple:
            return {"$": "tuple", "items": [self.encode(v, f"{where}[{i}]") for i, v in enumerate(value)]}
        if kind is frozenset:
            return {"$": "frozenset", "items": [self.encode(v, f"{where}{{}}") for v in value]}
        if kind is bytes:
            return {"$": "bytes", "hex": value.hex()}
        if kind in (list, dict, set, np.ndarray, np.random.Generator):
            ref = self.numbered(value)
            if ref is not None:
                return ref
            n = self.ids[id(value)]
            if kind is list:
                return {"$": "list", "id": n, "items": [self.encode(v, f"{where}[{i}]") for i, v in enumerate(value)]}
            if kind is set:
                return {"$": "set", "id": n, "items": [self.encode(v, f"{where}{{}}") for v in value]}
            if kind is dict:
                if all(type(k) is str for k in value):
                    return {"$": "dict", "id": n,
                            "items": {k: self.encode(v, f"{where}[{k!r}]") for k, v in value.items()}}
                return {"$": "dict", "id": n, "pairs": [[self.encode(k, f"{where} key {k!r}"),
                                                         self.encode(v, f"{where}[{k!r}]")] for k, v in value.items()]}
            if kind is np.ndarray:
                dtype = _numeric_dtype(value.dtype, where)
                return {"$": "ndarray", "id": n, "dtype": dtype, "shape": list(value.shape),
                        "data": base64.b64encode(np.ascontiguousarray(value).tobytes()).decode("ascii"),
                        "fortran": bool(value.flags.f_contiguous and not value.flags.c_contiguous and value.ndim > 1),
                        "writeable": bool(value.flags.writeable)}
            bit_generator = value.bit_generator
            name = type(bit_generator).__name__
            if name not in BIT_GENERATORS or type(bit_generator) is not getattr(np.random, name):
                raise StateFormatError(f"{where}: a generator with bit generator {_class_name(type(bit_generator))} "
                                       "cannot be saved")
            return {"$": "generator", "id": n, "bit_generator": name,
                    "state": self.encode(bit_generator.state, f"{where}.bit_generator.state")}
        if isinstance(value, (type, types.FunctionType, types.BuiltinFunctionType, types.MethodType,
                              types.ModuleType)) or callable(value) and not hasattr(value, "__dict__"):
            raise StateFormatError(f"{where}: {value!r} is code, not data: it cannot be saved")
        if kind.__new__ is not object.__new__ or not (hasattr(value, "__dict__") or hasattr(kind, "__slots__")):
            raise StateFormatError(f"{where}: a {_class_name(kind)} cannot be saved (not a plain object)")
        name = self.project_class(kind, where)
        ref = self.numbered(value)
        if ref is not None:
            return ref
        n = self.ids[id(value)]
        fields = _fields(value)
        if not all(type(k) is str for k in fields):
            raise StateFormatError(f"{where}: a {name} with attribute names that are not str cannot be saved")
        return {"$": "object", "class": name, "id": n,
                "fields": {k: self.encode(v, f"{where}.{k}") for k, v in fields.items()}}


def encode_state(state: Any, model: str, packages: Iterable[str]) -> bytes:
    """The bytes of `state` (a value of the grammar above) for the FMU class `model`."""
    try:
        tree = _Encoder(packages).encode(state, "state")
    except RecursionError:
        raise StateFormatError("the state is nested too deeply to be saved") from None
    payload = json.dumps(tree, allow_nan=False, separators=(",", ":"), ensure_ascii=False).encode("utf-8")
    return pack(model, payload)


# -- decoding -----------------------------------------------------------------------------------

def resolve_class(name: str, packages: Iterable[str]) -> type:
    """The class `name` ("module.QualName") defined in an imported module of `packages`.

    Only `sys.modules` is looked at (nothing is imported); the class must be defined in that
    module (its __module__ and __qualname__ are `name`): a function, or a class that a
    project module imported from elsewhere (subprocess.Popen ...), is refused.
    """
    packages = tuple(packages)
    if not isinstance(name, str) or not name or name.split(".")[0] not in packages:
        raise StateFormatError(f"class {name!r} is not allowed in a state: only classes of the packages "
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
    raise StateFormatError(f"class {name!r} is not allowed in a state: no such class defined in the "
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


class _Decoder:
    def __init__(self, packages: Iterable[str]) -> None:
        self.packages = tuple(packages)
        self.objects: dict[int, object] = {}

    def fail(self, where: str, what: str):
        raise StateFormatError(f"not the expected structure at {where}: {what}")

    def register(self, node: dict, value: object, where: str) -> None:
        n = node["id"]
        if type(n) is not int or n in self.objects:
            self.fail(where, f"object number {n!r} is not new")
        self.objects[n] = value

    def items(self, node: dict, where: str) -> list:
        items = node["items"]
        if type(items) is not list:
            self.fail(where, "'items' is not a list")
        return items

    def hexbytes(self, text: Any, where: str) -> bytes:
        if type(text) is not str:
            self.fail(where, "hex digits expected")
        try:
            return bytes.fromhex(text)
        except ValueError:
            self.fail(where, "hex digits expected")

    def dtype(self, text: Any, where: str) -> np.dtype:
        if type(text) is not str or not _DTYPE.match(text):
            self.fail(where, f"dtype {text!r} is not a numeric numpy dtype")
        try:
            return np.dtype(text)
        except TypeError:
            self.fail(where, f"dtype {text!r} is not a numeric numpy dtype")

    def decode(self, node: Any, where: str) -> Any:
        kind = type(node)
        if node is None or kind in (bool, int, str, float):
            return node
        if kind is not dict:
            self.fail(where, f"a JSON {kind.__name__} outside a tagged value")
        tag = node.get("$")
        if tag == "dict":
            keys = set(node)
            if keys != {"$", "id", "items"} and keys != {"$", "id", "pairs"}:
                self.fail(where, f"a dict with the keys {sorted(keys)}")
        elif tag == "enum":
            keys = set(node)
            if keys != {"$", "class", "name"} and keys != {"$", "class", "value"}:
                self.fail(where, f"an enum with the keys {sorted(keys)}")
        elif tag not in _STRUCTURE:
            self.fail(where, f"unknown kind {tag!r}")
        elif set(node) != _STRUCTURE[tag]:
            self.fail(where, f"a {tag} with the keys {sorted(node)} (expected {sorted(_STRUCTURE[tag])})")
        return getattr(self, f"_{tag}")(node, where)

    def _ref(self, node, where):
        n = node["id"]
        if type(n) is not int or n not in self.objects:
            self.fail(where, f"a reference to object {n!r}, not decoded before it")
        return self.objects[n]

    def _float(self, node, where):
        bits = self.hexbytes(node["bits"], where)
        if len(bits) != _FLOAT_BITS.size:
            self.fail(where, "a float of 8 bytes expected")
        (value,) = _FLOAT_BITS.unpack(bits)
        if math.isfinite(value):
            self.fail(where, "a finite float written as bits")
        return value

    def _tuple(self, node, where):
        return tuple(self.decode(v, f"{where}[{i}]") for i, v in enumerate(self.items(node, where)))

    def _list(self, node, where):
        value: list = []
        self.register(node, value, where)
        value.extend(self.decode(v, f"{where}[{i}]") for i, v in enumerate(self.items(node, where)))
        return value

    def _hashable(self, value, where):
        try:
            hash(value)
        except TypeError:
            self.fail(where, f"an unhashable {type(value).__name__} as a key or set member")
        return value

    def _set(self, node, where):
        value: set = set()
        self.register(node, value, where)
        value.update(self._hashable(self.decode(v, f"{where}{{}}"), where) for v in self.items(node, where))
        return value

    def _frozenset(self, node, where):
        return frozenset(self._hashable(self.decode(v, f"{where}{{}}"), where) for v in self.items(node, where))

    def _bytes(self, node, where):
        return self.hexbytes(node["hex"], where)

    def _dict(self, node, where):
        value: dict = {}
        self.register(node, value, where)
        if "items" in node:
            items = node["items"]
            if type(items) is not dict:
                self.fail(where, "'items' is not a JSON object")
            for k, v in items.items():
                value[k] = self.decode(v, f"{where}[{k!r}]")
        else:
            pairs = node["pairs"]
            if type(pairs) is not list:
                self.fail(where, "'pairs' is not a list")
            for pair in pairs:
                if type(pair) is not list or len(pair) != 2:
                    self.fail(where, "a pair is not [key, value]")
                key = self._hashable(self.decode(pair[0], f"{where} key"), where)
                value[key] = self.decode(pair[1], f"{where}[{key!r}]")
        return value

    def _ndarray(self, node, where):
        dtype = self.dtype(node["dtype"], where)
        shape = node["shape"]
        if type(shape) is not list or not all(type(s) is int and s >= 0 for s in shape) or len(shape) > 32:
            self.fail(where, f"shape {shape!r}")
        if type(node["data"]) is not str or type(node["fortran"]) is not bool or type(node["writeable"]) is not bool:
            self.fail(where, "data, fortran or writeable of the wrong type")
        try:
            data = base64.b64decode(node["data"], validate=True)
        except (binascii.Error, ValueError):
            self.fail(where, "data is not base64")
        if len(data) != math.prod(shape) * dtype.itemsize:
            self.fail(where, f"{len(data)} bytes of data for shape {shape} and dtype {dtype}")
        value = np.frombuffer(data, dtype=dtype).reshape(shape).copy()
        if node["fortran"]:
            value = np.asfortranarray(value)
        value.flags.writeable = node["writeable"]
        self.register(node, value, where)
        return value

    def _numpy(self, node, where):
        dtype = self.dtype(node["dtype"], where)
        data = self.hexbytes(node["hex"], where)
        if len(data) != dtype.itemsize:
            self.fail(where, f"{len(data)} bytes for a numpy {dtype} scalar")
        return np.frombuffer(data, dtype=dtype)[0]

    def _generator(self, node, where):
        name = node["bit_generator"]
        if name not in BIT_GENERATORS:
            self.fail(where, f"bit generator {name!r} (allowed: {', '.join(BIT_GENERATORS)})")
        placeholder = object()
        self.register(node, placeholder, where)
        state = self.decode(node["state"], f"{where}.state")
        if type(state) is not dict or state.get("bit_generator") != name:
            self.fail(where, f"not a state of a {name} bit generator")
        bit_generator = getattr(np.random, name)()
        try:
            bit_generator.state = state
        except Exception as exc:
            self.fail(where, f"not a state of a {name} bit generator ({exc})")
        value = np.random.Generator(bit_generator)
        self.objects[node["id"]] = value
        return value

    def _enum(self, node, where):
        cls = resolve_class(node["class"], self.packages)
        if not issubclass(cls, enum.Enum):
            self.fail(where, f"{node['class']} is not an enumeration")
        if "name" in node:
            member = cls._member_map_.get(node["name"]) if type(node["name"]) is str else None
            if member is None:
                self.fail(where, f"{node['class']} has no member {node['name']!r}")
            return member
        if not issubclass(cls, enum.Flag) or type(node["value"]) is not int:
            self.fail(where, f"{node['class']} by value {node['value']!r}")
        try:
            return cls(node["value"])
        except ValueError:
            self.fail(where, f"{node['class']} has no value {node['value']!r}")

    def _object(self, node, where):
        cls = resolve_class(node["class"], self.packages)
        if issubclass(cls, (enum.Enum, BaseException)) or cls.__new__ is not object.__new__:
            self.fail(where, f"{node['class']} is not a plain class")
        fields = node["fields"]
        if type(fields) is not dict:
            self.fail(where, "'fields' is not a JSON object")
        value = object.__new__(cls)
        self.register(node, value, where)
        for name, field in fields.items():
            if not name.isidentifier() or name.startswith("__"):
                self.fail(where, f"field name {name!r}")
            descriptor = inspect.getattr_static(cls, name, None)
            if hasattr(type(descriptor), "__set__") and not isinstance(descriptor, types.MemberDescriptorType):
                self.fail(where, f"field {name!r} is a property or descriptor of {node['class']}")
            object.__setattr__(value, name, self.decode(field, f"{where}.{name}"))
        return value


def decode_state(data: bytes, model: str, packages: Iterable[str]) -> Any:
    """The state value in `data` (bytes of `encode_state` for `model`); else StateFormatError (why)."""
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
        raise StateFormatError("the payload is nested too deeply") from None
    except (UnicodeDecodeError, ValueError) as exc:
        raise StateFormatError(f"the payload is not valid JSON: {exc}") from None
    try:
        return _Decoder(packages).decode(tree, "state")
    except RecursionError:
        raise StateFormatError("the payload is nested too deeply") from None
