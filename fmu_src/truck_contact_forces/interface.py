"""The variable table of the `ContactForceEstimator` FMU (docs/method.md section 6.1).

One table defines every FMU variable: name, type, causality, variability, unit, display unit,
description, start value, min and max. The FMU class registers its variables from it and the build
writes `modelDescription.xml` from it, so the two cannot disagree. The table is generated from
the signal table (`truck_contract.signals`) and the parameter dataclasses (`VehicleParameters`,
`ObserverSettings`); parameter start values are the vehicle set `DEFAULT_VEHICLE` and the
settings' defaults; each variable's value reference is its entry in `VALUE_REFERENCES`. No FMI library is
imported here.
"""

from __future__ import annotations

import dataclasses

from truck_contract.fmi import FmuVariable, parameter_variables
from truck_contract.parameter_fields import ParameterError
from truck_contract.signals import ADAPTED, DERIVATIVES, FORCES, INPUTS, Status
from truck_contract.vehicle import VehicleParameters, load_vehicle_parameters

from .settings import PARAMETER_FIELDS, ObserverSettings

DEFAULT_VEHICLE = "road_truck_18t"
"""Parameter set whose values are the FMU's parameter start values."""

DEFAULT_EXPERIMENT = {"start_time": 0.0, "stop_time": 15.0, "step_size": 0.01}  # s, both estimator FMUs

ROLL_CENTRE_AT_AXLE = -1.0
"""FMU value of h_rc_f / h_rc_r meaning "at the axle CG, h_rc = h_a" (the paper's assumption 1)."""
_ROLL_CENTRE_OF = {"h_rc_f": "h_a_f", "h_rc_r": "h_a_r"}

VALUE_REFERENCES: dict[str, int] = {
    # inputs
    "delta": 0, "T_f": 1, "T_r": 2, "yaw_rate": 3, "omega_f": 4, "omega_r": 5, "a_x": 6, "a_y": 7, "F_s_fl": 8,
    "F_s_fr": 9, "F_s_rl": 10, "F_s_rr": 11, "a_z_f": 12, "a_z_r": 13, "a_phi_f": 14, "a_phi_r": 15,
    # outputs
    "F_x_f": 16, "F_x_r": 17, "F_y_f": 18, "F_y_r": 19, "F_z_fl": 20, "F_z_fr": 21, "F_z_rl": 22, "F_z_rr": 23,
    "yaw_acceleration_est": 24, "omega_f_dot_est": 25, "omega_r_dot_est": 26, "m_est": 27, "l_f_est": 28,
    "I_z_est": 29, "estimator_status": 30, "estimate_valid": 31,
    # parameters
    "m": 32, "I_z": 33, "l_f": 34, "l_r": 35, "I_w_f": 36, "I_w_r": 37, "r_w_f": 38, "r_w_r": 39, "m_a_f": 40,
    "m_a_r": 41, "I_a_f": 42, "I_a_r": 43, "l_t_f": 44, "l_t_r": 45, "l_s_f": 46, "l_s_r": 47, "h_a_f": 48,
    "h_a_r": 49, "h_rc_f": 50, "h_rc_r": 51, "f_rr": 52, "roll_stiffness_ratio_f": 53, "roll_stiffness_ratio_r": 54,
    "payload_gyration_radius": 55, "damper_time_constant_f": 56, "damper_time_constant_r": 57,
    "body_roll_frequency": 58, "tyre_slip_stiffness_f": 59, "tyre_slip_stiffness_r": 60,
    "tyre_relaxation_length_f": 61, "tyre_relaxation_length_r": 62, "spring_frequency_f": 63,
    "spring_frequency_r": 64, "roll_lever": 65, "I_y_s": 66, "payload_roll_lever": 67, "observer": 68,
    "lateral_mode": 69, "discretisation": 70, "lead_compensation": 71, "n_substeps": 72, "K_r": 73, "K_wf": 74,
    "K_wr": 75, "tau_eq": 76, "alpha_r": 77, "alpha_wf": 78, "alpha_wr": 79, "lambda_r": 80, "lambda_wf": 81,
    "lambda_wr": 82, "L_r": 83, "L_wf": 84, "L_wr": 85, "q_r": 86, "noise_r": 87, "hold_max": 88,
    "payload_adaptation": 89, "payload_time_constant": 90, "payload_a_x_max": 91, "spring_tracking": 92,
    "noise_F_s": 93, "q_F_s_sum": 94, "q_F_s_gain": 95, "q_F_s_level": 96, "q_F_s_rate": 97, "delta_min": 98,
    "delta_max": 99, "v_standstill": 100, "yaw_model": 101, "noise_yaw_model": 102, "q_yaw_model_slip": 103,
    "q_yaw_model_a_y": 104, "q_yaw_model_bias": 105, "wheel_model": 106, "q_wheel_model": 107, "noise_T": 108,
    "noise_omega": 109, "q_wheel_model_bias": 110, "lateral_filter": 111, "q_lateral_filter": 112, "noise_a_y": 113,
    "twin_spacing_r": 114, "wheel_moments": 115,
}
"""The value reference of every variable of both estimator FMUs: part of the contract, never renumbered. The
order of the signal table and of the parameter dataclasses' fields is free; a new variable takes the next
number."""


def _vehicle_start_values(vehicle: VehicleParameters) -> dict:
    values = dataclasses.asdict(vehicle)
    for roll_centre, axle_height in _ROLL_CENTRE_OF.items():
        if values[roll_centre] == values[axle_height]:
            values[roll_centre] = ROLL_CENTRE_AT_AXLE
    return values


def estimator_variables(vehicle: VehicleParameters | None = None,
                        settings: ObserverSettings | None = None) -> tuple[FmuVariable, ...]:
    """Every variable of the estimator FMU, parameters starting at `vehicle` and `settings`, in the order of
    their value references (`VALUE_REFERENCES`: 0, 1, 2, ..., as the FMUs number them)."""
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
    parameters = (parameter_variables(dataclasses.fields(VehicleParameters), _vehicle_start_values(vehicle),
                                      roll_centre_notes)
                  + parameter_variables(PARAMETER_FIELDS.values(), settings.values()))
    variables = inputs + outputs + parameters
    if sorted(v.name for v in variables) != sorted(VALUE_REFERENCES):
        unnumbered = sorted({v.name for v in variables} - set(VALUE_REFERENCES))
        raise ValueError(f"the estimator's variables are not those of VALUE_REFERENCES (without a value reference: "
                         f"{', '.join(unnumbered) or 'none'})")
    if sorted(VALUE_REFERENCES.values()) != list(range(len(VALUE_REFERENCES))):
        raise ValueError("VALUE_REFERENCES must number the variables 0, 1, 2, ... without a gap or a repeat")
    return tuple(sorted(variables, key=lambda v: VALUE_REFERENCES[v.name]))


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
    for f in PARAMETER_FIELDS.values():
        kind = type(f.default)  # bool, int or float
        settings_values[f.name] = kind(values[f.name])
    errors, vehicle, settings = [], None, None
    try:
        vehicle = VehicleParameters(**vehicle_values)
    except ParameterError as exc:
        errors.append(str(exc))
    try:
        settings = ObserverSettings.from_values(**settings_values)
    except ParameterError as exc:
        errors.append(str(exc))
    if errors:
        raise ParameterError("; ".join(errors))
    return vehicle, settings
