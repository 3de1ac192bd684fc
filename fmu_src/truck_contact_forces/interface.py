"""The variable table of the `ContactForceEstimator` FMU (SPEC 6.1), and the SI units it uses.

One table defines every FMU variable: name, type, causality, variability, unit, description
and start value. The FMU class registers its variables from it and `build_fmu.py` writes the
units of `modelDescription.xml` from it, so the two cannot disagree. The table itself is
derived from the signal table (`signals`) and the parameter dataclasses (`parameters`). No
FMI library is imported here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from .parameters import ObserverSettings, VehicleParameters, load_vehicle_parameters
from .signals import DERIVATIVES, FORCES, INPUTS, Status

DEFAULT_VEHICLE = "road_truck_18t"
"""Parameter set whose values are the FMU's parameter start values."""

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
}


@dataclass(frozen=True)
class FmuVariable:
    """One FMU scalar variable."""

    name: str
    type: str          # "Real", "Integer" or "Boolean"
    causality: str     # "input", "output" or "parameter"
    variability: str   # "continuous", "discrete" or "fixed"
    unit: str          # FMI unit name (key of UNITS) or "" for none
    description: str
    start: Any = None  # inputs and parameters only


def _parameter_variables(cls: type, defaults: Any) -> list[FmuVariable]:
    variables = []
    for f in dataclasses.fields(cls):
        value = getattr(defaults, f.name)
        kind = "Boolean" if isinstance(value, bool) else "Integer" if isinstance(value, int) else "Real"
        description = f.metadata["description"]
        if "choices" in f.metadata:
            description += ": " + ", ".join(f"{k} {v}" for k, v in f.metadata["choices"].items())
        variables.append(FmuVariable(f.name, kind, "parameter", "fixed", f.metadata["unit"], description,
                                     value))
    return variables


def estimator_variables(vehicle: VehicleParameters | None = None,
                        settings: ObserverSettings | None = None) -> tuple[FmuVariable, ...]:
    """Every variable of the estimator FMU, parameters starting at `vehicle` and `settings`."""
    vehicle = vehicle if vehicle is not None else load_vehicle_parameters(DEFAULT_VEHICLE)
    settings = settings if settings is not None else ObserverSettings()
    inputs = [FmuVariable(s.name, "Real", "input", "continuous", s.unit, s.description, 0.0) for s in INPUTS]
    outputs = [FmuVariable(s.name, "Real", "output", "continuous", s.unit, s.description)
               for s in FORCES + DERIVATIVES]
    outputs += [
        FmuVariable("estimator_status", "Integer", "output", "discrete", "",
                    "Bit mask of the estimate's condition (0: ok): " + ", ".join(
                        f"{bit} {text}" for bit, text in Status.DESCRIPTIONS.items())),
        FmuVariable("estimate_valid", "Boolean", "output", "discrete", "",
                    "True when all eight forces are fresh estimates from converged observers"),
    ]
    return tuple(inputs + outputs + _parameter_variables(VehicleParameters, vehicle)
                 + _parameter_variables(ObserverSettings, settings))


VEHICLE_PARAMETER_NAMES = tuple(f.name for f in dataclasses.fields(VehicleParameters))
OBSERVER_SETTING_NAMES = tuple(f.name for f in dataclasses.fields(ObserverSettings))
