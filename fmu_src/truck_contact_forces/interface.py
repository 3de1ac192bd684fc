"""The variable table of the `ContactForceEstimator` FMU (SPEC 6.1), and the SI units it uses.

One table defines every FMU variable: name, type, causality, variability, unit, description
and start value. The FMU class registers its variables from it and `build_fmu.py` writes the
units of `modelDescription.xml` from it, so the two cannot disagree. The table itself is
derived from the signal table (`signals`) and the parameter dataclasses (`parameters`). No
FMI library is imported here.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from .parameters import ObserverSettings, ParameterError, VehicleParameters, load_vehicle_parameters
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

# FMI 2.0 display units: name -> (unit, factor); value in the display unit = factor * value.
DISPLAY_UNITS: dict[str, tuple[str, float]] = {
    "deg": ("rad", 180.0 / math.pi),
    "deg/s": ("rad/s", 180.0 / math.pi),
    "rpm": ("rad/s", 30.0 / math.pi),
    "km/h": ("m/s", 3.6),
    "kN": ("N", 1e-3),
}
_DISPLAY_UNIT_OF_UNIT = {"rad": "deg", "m/s": "km/h", "N": "kN"}
_DISPLAY_UNIT_OF_NAME = {"yaw_rate": "deg/s", "omega_f": "rpm", "omega_r": "rpm"}


def display_unit(name: str, unit: str) -> str:
    """The unit a vehicle engineer reads `name` in (deg, deg/s, rpm, km/h, kN), or "" for `unit`."""
    shown = _DISPLAY_UNIT_OF_NAME.get(name, _DISPLAY_UNIT_OF_UNIT.get(unit, ""))
    return shown if shown and DISPLAY_UNITS[shown][0] == unit else ""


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


ROLL_CENTRE_AT_AXLE = -1.0
"""FMU value of h_rc_f / h_rc_r meaning "at the axle CG, h_rc = h_a" (the paper's assumption 1)."""
_ROLL_CENTRE_OF = {"h_rc_f": "h_a_f", "h_rc_r": "h_a_r"}


def _parameter_variables(cls: type, defaults: Any) -> list[FmuVariable]:
    variables = []
    for f in dataclasses.fields(cls):
        value = getattr(defaults, f.name)
        if f.name in _ROLL_CENTRE_OF and value == getattr(defaults, _ROLL_CENTRE_OF[f.name]):
            value = ROLL_CENTRE_AT_AXLE
        kind = "Boolean" if isinstance(value, bool) else "Integer" if isinstance(value, int) else "Real"
        meta = f.metadata
        description = meta["description"]
        if "choices" in meta:
            description += ": " + ", ".join(f"{k} {v}" for k, v in meta["choices"].items())
        elif "strict" in meta:
            unit = f" {meta['unit']}" if meta["unit"] else ""
            description += f" ({'>' if meta['strict'] else '>='} {meta['minimum']:g}{unit}" + (
                f", <= {meta['maximum']:g}{unit})" if meta["maximum"] != float("inf") else ")")
        if f.name in _ROLL_CENTRE_OF:
            description += (f"; {ROLL_CENTRE_AT_AXLE:g} (or any negative value): equal to "
                            f"{_ROLL_CENTRE_OF[f.name]}, the paper's assumption 1")
        variables.append(FmuVariable(f.name, kind, "parameter", "fixed", meta["unit"], description, value))
    return variables


def estimator_variables(vehicle: VehicleParameters | None = None,
                        settings: ObserverSettings | None = None) -> tuple[FmuVariable, ...]:
    """Every variable of the estimator FMU, parameters starting at `vehicle` and `settings`."""
    vehicle = vehicle if vehicle is not None else load_vehicle_parameters(DEFAULT_VEHICLE)
    settings = settings if settings is not None else ObserverSettings()
    inputs = [FmuVariable(s.name, "Real", "input", "continuous", s.unit,
                          f"{s.description}; |value| > {s.limit:g} {s.unit} is treated as a sensor fault", 0.0)
              for s in INPUTS]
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


def parameters_from_fmu_values(values: dict) -> tuple[VehicleParameters, ObserverSettings]:
    """Build the core's parameters from FMU parameter values (by name, FMI-typed).

    Raises ParameterError listing every value out of range, of both dataclasses.
    """
    vehicle_values = {}
    for f in dataclasses.fields(VehicleParameters):
        value = float(values[f.name])
        if f.name in _ROLL_CENTRE_OF and value < 0.0:
            value = math.nan  # VehicleParameters: roll centre at the axle CG
        vehicle_values[f.name] = value
    settings_values = {}
    for f in dataclasses.fields(ObserverSettings):
        kind = type(f.default)  # bool, int or float
        settings_values[f.name] = kind(values[f.name])
    errors, vehicle, settings = [], None, None
    try:
        vehicle = VehicleParameters(**vehicle_values)
    except ParameterError as exc:
        errors.append(str(exc))
    try:
        settings = ObserverSettings(**settings_values)
    except ParameterError as exc:
        errors.append(str(exc))
    if errors:
        raise ParameterError("; ".join(errors))
    return vehicle, settings
