"""The variable table of the `ContactForceEstimator` FMU (docs/method.md section 6.1).

One table defines every FMU variable: name, type, causality, variability, unit, display unit,
description, start value, min and max. The FMU class registers its variables from it and the build
writes `modelDescription.xml` from it, so the two cannot disagree. The table is generated from
the signal table (`truck_contract.signals`) and the parameter dataclasses (`VehicleParameters`,
`ObserverSettings`); parameter start values are the vehicle set `DEFAULT_VEHICLE` and the
settings' defaults. No FMI library is imported here.
"""

from __future__ import annotations

import dataclasses

from truck_contract.fmi import FmuVariable, parameter_variables
from truck_contract.parameter_fields import ParameterError
from truck_contract.signals import ADAPTED, DERIVATIVES, FORCES, INPUTS, Status
from truck_contract.vehicle import VehicleParameters, load_vehicle_parameters

from .settings import ObserverSettings

DEFAULT_VEHICLE = "road_truck_18t"
"""Parameter set whose values are the FMU's parameter start values."""

DEFAULT_EXPERIMENT = {"start_time": 0.0, "stop_time": 15.0, "step_size": 0.01}  # s, both estimator FMUs

ROLL_CENTRE_AT_AXLE = -1.0
"""FMU value of h_rc_f / h_rc_r meaning "at the axle CG, h_rc = h_a" (the paper's assumption 1)."""
_ROLL_CENTRE_OF = {"h_rc_f": "h_a_f", "h_rc_r": "h_a_r"}


def _vehicle_start_values(vehicle: VehicleParameters) -> dict:
    values = dataclasses.asdict(vehicle)
    for roll_centre, axle_height in _ROLL_CENTRE_OF.items():
        if values[roll_centre] == values[axle_height]:
            values[roll_centre] = ROLL_CENTRE_AT_AXLE
    return values


def estimator_variables(vehicle: VehicleParameters | None = None,
                        settings: ObserverSettings | None = None) -> tuple[FmuVariable, ...]:
    """Every variable of the estimator FMU, parameters starting at `vehicle` and `settings`."""
    vehicle = vehicle if vehicle is not None else load_vehicle_parameters(DEFAULT_VEHICLE)
    settings = settings if settings is not None else ObserverSettings()
    # min, max: the plausibility limit, the range the estimator is designed for (section 5.4)
    inputs = [FmuVariable(s.name, "Real", "input", "continuous", s.unit,
                          f"{s.description}; |value| > {s.limit:g} {s.unit} is treated as a sensor fault: the sample "
                          f"is skipped, not refused (forces held, estimator_status bit {Status.INPUT_NOT_FINITE})",
                          0.0, s.display_unit, minimum=-s.limit, maximum=s.limit)
              for s in INPUTS]
    outputs = [FmuVariable(s.name, "Real", "output", "continuous", s.unit, s.description, None, s.display_unit)
               for s in FORCES + DERIVATIVES + ADAPTED]
    outputs += [
        FmuVariable("estimator_status", "Integer", "output", "discrete", "",
                    "Bit mask of the estimate's condition (0: ok): " + ", ".join(
                        f"{bit} {text}" for bit, text in Status.DESCRIPTIONS.items()),
                    minimum=0, maximum=sum(Status.DESCRIPTIONS)),  # max: every bit set
        FmuVariable("estimate_valid", "Boolean", "output", "discrete", "",
                    "True when all eight forces are fresh estimates from converged observers"),
    ]
    roll_centre_notes = {name: f"{ROLL_CENTRE_AT_AXLE:g} (or any negative value): equal to {axle}, the paper's "
                               "assumption 1" for name, axle in _ROLL_CENTRE_OF.items()}
    parameters = (parameter_variables(VehicleParameters, _vehicle_start_values(vehicle), roll_centre_notes)
                  + parameter_variables(ObserverSettings, dataclasses.asdict(settings)))
    return tuple(inputs + outputs + parameters)


def parameters_from_fmu_values(values: dict) -> tuple[VehicleParameters, ObserverSettings]:
    """Build the core's parameters from FMU parameter values (by name, FMI-typed).

    Raises ParameterError listing every value out of range, of both dataclasses.
    """
    vehicle_values = {}
    for f in dataclasses.fields(VehicleParameters):
        value = float(values[f.name])
        if f.name in _ROLL_CENTRE_OF and value < 0.0:
            value = None  # VehicleParameters: roll centre at the axle CG (a NaN stays NaN: refused)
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
