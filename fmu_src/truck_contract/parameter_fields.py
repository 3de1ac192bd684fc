"""Parameters with their unit, meaning and admissible range, declared once in a dataclass field.

Both cores declare their parameters as frozen dataclasses whose fields come from the helpers
below (`quantity`, `choice`, `names`, `count`, `switch`). From that one declaration
`field_errors` checks a value and writes the message a user can act on, and
`fmi.parameter_variables` writes the FMU variable with the range in its description and as its
`min` and `max` (`fmi_range`), so the check, the documentation and what a host enforces cannot
disagree.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

from .codes import Code


class ParameterError(ValueError):
    """A parameter is missing, has the wrong unit or is out of its admissible range."""


def quantity(unit: str, description: str, minimum: float = 0.0, *, strict: bool = True,
             maximum: float = math.inf, default: Any = dataclasses.MISSING, zero_means: str = "") -> Any:
    """A real parameter [unit]: > minimum (>= if not `strict`) and <= maximum.

    `zero_means`: 0 is admissible too and means what the text says (e.g. "from L_r by Levant's
    rule"): a value the core derives when the user leaves the parameter at 0.
    """
    return dataclasses.field(default=default, metadata=dict(
        kind="quantity", unit=unit, description=description, minimum=minimum, strict=strict, maximum=maximum,
        zero_means=zero_means))


def choice(description: str, codes: type[Code], default: Code) -> Any:
    """An integer parameter that takes one of the members of `codes`."""
    return dataclasses.field(default=int(default), metadata=dict(
        kind="choice", unit="", description=description, codes=codes))


def names(description: str, available: Callable[[], list[str]], default: str) -> Any:
    """A string parameter that names one of `available()` (e.g. a bundled vehicle set)."""
    return dataclasses.field(default=default, metadata=dict(
        kind="name", unit="", description=description, available=available))


def count(description: str, minimum: int, maximum: int, default: int) -> Any:
    """An integer parameter in [minimum, maximum] (a number of sub-steps, a seed)."""
    return dataclasses.field(default=default, metadata=dict(
        kind="count", unit="", description=description, minimum=minimum, maximum=maximum))


def switch(description: str, default: bool) -> Any:
    """A Boolean parameter."""
    return dataclasses.field(default=default, metadata=dict(kind="switch", unit="", description=description))


def admissible_values(f: dataclasses.Field) -> str:
    """The admissible values of a field as a user reads them: '> 0 kg and <= 1e+06 kg', '1 paper, 2 lateral'."""
    meta = f.metadata
    kind = meta["kind"]
    if kind == "choice":
        return meta["codes"].choices_text()
    if kind == "name":
        return "one of " + ", ".join(meta["available"]())
    if kind == "count":
        return f"an integer from {meta['minimum']} to {meta['maximum']}"
    if kind == "switch":
        return "true or false"
    unit = f" {meta['unit']}" if meta["unit"] else ""
    text = f"{'>' if meta['strict'] else '>='} {meta['minimum']:g}{unit}"
    if math.isfinite(meta["maximum"]):
        text += f" and <= {meta['maximum']:g}{unit}"
    if meta["zero_means"]:
        text = f"0 ({meta['zero_means']}) or {text}"
    return text


def fmi_range(f: dataclasses.Field) -> tuple[float | int | None, float | int | None]:
    """The field's FMI `min` and `max` (FMI 2.0 section 2.2.7: inclusive, "value >= min"); None: no attribute.

    The smallest closed interval that holds every admissible value, so that a host never refuses
    a value the check accepts: a strict bound (> minimum) gives min = minimum, `zero_means` gives
    min <= 0, an infinite bound no attribute. What the interval holds beyond the admissible values
    (a strict bound itself; the values between 0 and the minimum of a `zero_means` field) the check
    still refuses at fmi2ExitInitializationMode, with the text of `admissible_values`, which the
    variable's description shows. Choices: their smallest and largest code; names and switches: none.
    """
    meta = f.metadata
    kind = meta["kind"]
    if kind == "choice":
        codes = [member.value for member in meta["codes"]]
        return min(codes), max(codes)
    if kind == "count":
        return meta["minimum"], meta["maximum"]
    if kind != "quantity":
        return None, None
    minimum = min(meta["minimum"], 0.0) if meta["zero_means"] else meta["minimum"]
    return (minimum if math.isfinite(minimum) else None,
            meta["maximum"] if math.isfinite(meta["maximum"]) else None)


def _is_admissible(f: dataclasses.Field, value: Any) -> bool:
    meta = f.metadata
    kind = meta["kind"]
    if kind == "switch":
        return isinstance(value, bool)
    if isinstance(value, bool):
        return False
    if kind == "choice":
        return isinstance(value, int) and value in {member.value for member in meta["codes"]}
    if kind == "name":
        return isinstance(value, str) and value in meta["available"]()
    if kind == "count":
        return isinstance(value, int) and meta["minimum"] <= value <= meta["maximum"]
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        return False
    if value == 0 and meta["zero_means"]:
        return True
    too_low = value <= meta["minimum"] if meta["strict"] else value < meta["minimum"]
    return not too_low and value <= meta["maximum"]


def field_errors(obj: Any) -> list[str]:
    """One message per parameter field (declared by the helpers above) of the dataclass instance `obj` outside its
    admissible values; its other fields (a group of parameters in a dataclass of its own) are not checked here."""
    errors = []
    for f in dataclasses.fields(obj):
        if "kind" not in f.metadata:
            continue
        value = getattr(obj, f.name)
        if not _is_admissible(f, value):
            unit = f" {f.metadata['unit']}" if f.metadata["unit"] else ""
            shown = f"{value:g}" if isinstance(value, float) else repr(value)
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            problem = ("is not a finite number" if f.metadata["kind"] == "quantity"
                       and not (number and math.isfinite(value)) else "is out of range")
            description = f.metadata["description"]
            errors.append(f"parameter '{f.name}' = {shown}{unit} {problem}: "
                          f"{description[0].lower()}{description[1:]} must be {admissible_values(f)}")
    return errors


def check_fields(obj: Any) -> None:
    """Raise ParameterError listing every parameter field of `obj` outside its admissible values."""
    errors = field_errors(obj)
    if errors:
        raise ParameterError("; ".join(errors))
