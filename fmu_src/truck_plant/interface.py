"""The variable table of the `TruckPlant` FMU (docs/method.md section 6.2), generated like the estimator's.

Outputs: every estimator input under its name (as the sensors deliver it), the true forces
under the estimator's output names with the suffix `_true`, and states to plot. Inputs: the
driver's commands. Parameters: the fields of `PlantSettings`.
"""

from __future__ import annotations

import dataclasses

from truck_contract.fmi import FmuVariable, parameter_variables
from truck_contract.signals import FORCES, INPUTS

from .settings import PlantSettings

COMMANDS = (
    ("steering_cmd", "rad", "Road-wheel steering angle command of the front axle, positive to the left"),
    ("T_drive_f", "N.m", "Drive torque on the front axle (0 for a 4x2 truck)"),
    ("T_drive_r", "N.m", "Drive torque on the rear axle"),
    ("T_brake_f", "N.m", "Brake torque capacity on the front axle, >= 0 (opposes wheel rotation)"),
    ("T_brake_r", "N.m", "Brake torque capacity on the rear axle, >= 0"),
)
COMMAND_NAMES = tuple(name for name, _, _ in COMMANDS)

STATES = (
    ("speed", "m/s", "Speed of the CG"),
    ("side_slip", "rad", "Side-slip angle at the CG, atan(v_y / v_x)"),
    ("roll_angle", "rad", "Roll angle of the sprung body, positive left side up"),
    ("pitch_angle", "rad", "Pitch angle of the sprung body, positive nose down"),
    ("x_position", "m", "Position of the CG, x in the ground frame"),
    ("y_position", "m", "Position of the CG, y in the ground frame"),
    ("yaw_angle", "rad", "Heading angle"),
)


def plant_variables(settings: PlantSettings | None = None) -> tuple[FmuVariable, ...]:
    """Every variable of the plant FMU, parameters starting at `settings`."""
    settings = settings if settings is not None else PlantSettings()
    inputs = [FmuVariable(n, "Real", "input", "continuous", u, d, 0.0) for n, u, d in COMMANDS]
    outputs = [FmuVariable(s.name, "Real", "output", "continuous", s.unit, f"Measured: {s.description}",
                           None, s.display_unit) for s in INPUTS]
    outputs += [FmuVariable(f"{s.name}_true", "Real", "output", "continuous", s.unit, f"True: {s.description}")
                for s in FORCES]
    outputs += [FmuVariable(n, "Real", "output", "continuous", u, d) for n, u, d in STATES]
    parameters = parameter_variables(PlantSettings, dataclasses.asdict(settings))
    return tuple(inputs + outputs + parameters)
