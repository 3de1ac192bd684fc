"""The FMI vocabulary both FMUs share: the variable record, units and display units (no FMI library).

Each FMU's variable table is a tuple of `FmuVariable` rows generated from the signal table
(`signals`) and its parameter dataclasses. The FMU classes register their variables from that
table and the build writes `modelDescription.xml` (units, display units, descriptions, start
values, min and max) from it, so the two cannot disagree (docs/method.md section 6).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Iterable

from .parameter_fields import admissible_values, fmi_range

# FMI 2.0 unit definitions: unit name -> exponents of the SI base units (and rad).
UNITS: dict[str, dict[str, int]] = {
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "rad/s3": {"rad": 1, "s": -3},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "m": {"m": 1},
    "s": {"s": 1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "Hz": {"s": -1},
}

# FMI 2.0 display units: name -> (unit, factor); value in the display unit = factor * value.
DISPLAY_UNITS: dict[str, tuple[str, float]] = {
    "deg": ("rad", 180.0 / math.pi),
    "deg/s": ("rad/s", 180.0 / math.pi),
    "rpm": ("rad/s", 30.0 / math.pi),
    "km/h": ("m/s", 3.6),
    "kN": ("N", 1e-3),
}
DEFAULT_DISPLAY_UNITS: dict[str, str] = {"rad": "deg", "m/s": "km/h", "N": "kN"}
"""The unit a vehicle engineer reads a quantity of each SI unit in, unless its signal says otherwise."""


@dataclass(frozen=True)
class FmuVariable:
    """One FMU scalar variable, as `modelDescription.xml` declares it.

    `minimum`, `maximum`: FMI 2.0's inclusive `min` and `max` (section 2.2.7) in the variable's
    unit, None for no bound: a parameter's from its declaration (`parameter_fields.fmi_range`),
    an input's from its plausibility limit. `start` must lie within them.
    """

    name: str
    type: str          # "Real", "Integer", "Boolean" or "String"
    causality: str     # "input", "output" or "parameter"
    variability: str   # "continuous", "discrete" or "fixed"
    unit: str          # FMI unit name (key of UNITS) or "" for none
    description: str
    start: Any = None  # inputs and parameters only
    display_unit: str = ""
    minimum: float | int | None = None
    maximum: float | int | None = None

    def __post_init__(self) -> None:
        if self.unit and self.unit not in UNITS:
            raise ValueError(f"variable {self.name}: unit {self.unit!r} has no definition in fmi.UNITS")
        if (self.minimum is not None or self.maximum is not None) and self.type not in ("Real", "Integer"):
            raise ValueError(f"variable {self.name}: a {self.type} has no min or max in FMI 2.0")
        below = self.minimum is not None and self.start is not None and not self.start >= self.minimum
        above = self.maximum is not None and self.start is not None and not self.start <= self.maximum
        if below or above:
            raise ValueError(f"variable {self.name}: start {self.start!r} outside its range "
                             f"[{self.minimum}, {self.maximum}]")
        shown = self.display_unit or (DEFAULT_DISPLAY_UNITS.get(self.unit, "") if self.type == "Real" else "")
        if shown and DISPLAY_UNITS[shown][0] != self.unit:
            raise ValueError(f"variable {self.name}: display unit {shown} is not a unit of {self.unit}")
        object.__setattr__(self, "display_unit", shown)


def _fmi_type(value: Any) -> str:
    if isinstance(value, bool):
        return "Boolean"
    if isinstance(value, int):
        return "Integer"
    if isinstance(value, str):
        return "String"
    return "Real"


def parameter_variables(fields: Iterable[dataclasses.Field], values: dict[str, Any],
                        below_minimum: dict[str, str] | None = None) -> list[FmuVariable]:
    """One fixed parameter per parameter field (`parameter_fields`) of `fields`, starting at `values[name]`.

    The description is the field's, followed by its admissible values; min and max are the
    field's (`fmi_range`). `below_minimum[name]`: what a value below the field's minimum means in
    the FMU (e.g. a negative roll-centre height: at the axle CG), added to the description; such
    a variable has no min.
    """
    below_minimum = below_minimum or {}
    variables = []
    for f in fields:
        value = values[f.name]
        description = f.metadata["description"]
        if f.metadata["kind"] != "switch":
            description += f" ({admissible_values(f)})"
        minimum, maximum = fmi_range(f)
        if f.name in below_minimum:
            description += f"; {below_minimum[f.name]}"
            minimum = None
        variables.append(FmuVariable(f.name, _fmi_type(value), "parameter", "fixed", f.metadata["unit"],
                                     description, value, minimum=minimum, maximum=maximum))
    return variables
