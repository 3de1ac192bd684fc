"""A filter's state as a named tuple of floats, and the flat vector of float64 it is saved as.

Each filter of the estimator keeps its state in a `typing.NamedTuple` whose fields are floats or
tuples of floats (a covariance, per-channel values) or other such states, each annotated with
its unit: `ratio: Annotated[float, "-"] = 0.0`. Its default instance is the state before the
first sample, and gives every field's length. A condition kept in a state is 1.0 or 0.0
(`algebra.flag`). The filters' step functions take a state and return the next one; the
estimator's state is the tuple of its filters' states, and `flatten` lays it out as the one
vector both FMUs serialise and the generated C steps (`slots` names each entry).
"""

from __future__ import annotations

import re


def flatten(state) -> list:
    """The floats of `state` (a float, or a possibly nested tuple of them) in field order."""
    if isinstance(state, tuple):
        values = []
        for part in state:
            values.extend(flatten(part))
        return values
    return [state]


def unflatten(template, values):
    """`values` (a sequence as long as `flatten(template)`) in the structure of `template`."""
    iterator = iter(values)
    state = _rebuild(template, iterator)
    if next(iterator, None) is not None:
        raise ValueError("more values than the state has entries")
    return state


def _rebuild(template, iterator):
    if isinstance(template, tuple):
        parts = [_rebuild(part, iterator) for part in template]
        return type(template)(*parts) if hasattr(template, "_fields") else tuple(parts)
    try:
        return next(iterator)
    except StopIteration:
        raise ValueError("fewer values than the state has entries") from None


def length(template) -> int:
    return len(flatten(template))


_UNIT = re.compile(r"""Annotated\[.*?,\s*(["'])(.*)\1\]\s*$""")


def _units(cls) -> dict[str, str]:
    """The unit of each field from its annotation `Annotated[..., "unit"]`, read from the annotation's text
    (the modules use `from __future__ import annotations`; evaluating it would need the module's names)
    or from the type itself; "" without one."""
    units = {}
    for name, hint in cls.__annotations__.items():
        hint = getattr(hint, "__forward_arg__", hint)  # a NamedTuple keeps a text annotation as a ForwardRef
        if isinstance(hint, str):
            found = _UNIT.match(hint)
            units[name] = found.group(2) if found else ""
        else:
            units[name] = hint.__metadata__[0] if hasattr(hint, "__metadata__") else ""
    return units


def slots(template, name: str = "x", unit: str = "") -> list[tuple[str, str]]:
    """(name, unit) of each entry of `flatten(template)`: fields by name, tuple entries by index."""
    if hasattr(template, "_fields"):
        units = _units(type(template))
        found = []
        for field, part in zip(template._fields, template):
            found.extend(slots(part, f"{name}.{field}", units.get(field, "")))
        return found
    if isinstance(template, tuple):
        found = []
        for index, part in enumerate(template):
            found.extend(slots(part, f"{name}[{index}]", unit))
        return found
    return [(name, unit)]
