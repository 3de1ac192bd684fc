"""The variable table of the `TruckPlant` FMU (SPEC 6.2), generated like the estimator's.

Outputs: every estimator input under its SPEC 6.1 name (as the sensors deliver it), the true
forces under the estimator's output names with the suffix `_true`, and states to plot.
Inputs: the driver's commands. Parameters: which truck, mode, sensors, road.
"""

from __future__ import annotations

from truck_contact_forces.interface import FmuVariable
from truck_contact_forces.signals import FORCES, INPUTS

from .road import ROAD_CLASSES

MODES = {1: "dynamics (the reference plant)", 2: "prescribed_forces (the paper's set-up, SPEC 7)"}
SENSOR_PROFILES = {1: "ideal", 2: "realistic (SPEC 8)"}

COMMANDS = (
    ("steering_cmd", "rad", "Road-wheel steering angle command of the front axle, positive to the left"),
    ("T_drive_f", "N.m", "Drive torque on the front axle (0 for a 4x2 truck)"),
    ("T_drive_r", "N.m", "Drive torque on the rear axle"),
    ("T_brake_f", "N.m", "Brake torque capacity on the front axle, >= 0 (opposes wheel rotation)"),
    ("T_brake_r", "N.m", "Brake torque capacity on the rear axle, >= 0"),
)

STATES = (
    ("speed", "m/s", "Speed of the CG"),
    ("side_slip", "rad", "Side-slip angle at the CG, atan(v_y / v_x)"),
    ("roll_angle", "rad", "Roll angle of the sprung body, positive left side up"),
    ("pitch_angle", "rad", "Pitch angle of the sprung body, positive nose down"),
    ("x_position", "m", "Position of the CG, x in the ground frame"),
    ("y_position", "m", "Position of the CG, y in the ground frame"),
    ("yaw_angle", "rad", "Heading angle"),
)


def _choices(description: str, choices: dict) -> str:
    return description + ": " + ", ".join(f"{k} {v}" for k, v in choices.items())


def plant_variables() -> tuple[FmuVariable, ...]:
    """Every variable of the plant FMU."""
    inputs = [FmuVariable(n, "Real", "input", "continuous", u, d, 0.0) for n, u, d in COMMANDS]
    outputs = [FmuVariable(s.name, "Real", "output", "continuous", s.unit, f"Measured: {s.description}")
               for s in INPUTS]
    outputs += [FmuVariable(f"{s.name}_true", "Real", "output", "continuous", s.unit, f"True: {s.description}")
                for s in FORCES]
    outputs += [FmuVariable(n, "Real", "output", "continuous", u, d) for n, u, d in STATES]
    parameters = [
        FmuVariable("vehicle", "String", "parameter", "fixed", "",
                    "Truck: road_truck_18t or mining_truck_76t (vehicle and plant parameter sets)",
                    "road_truck_18t"),
        FmuVariable("mode", "Integer", "parameter", "fixed", "", _choices("Plant mode", MODES), 1),
        FmuVariable("sensor_profile", "Integer", "parameter", "fixed", "",
                    _choices("Sensor profile", SENSOR_PROFILES), 1),
        FmuVariable("sensor_seed", "Integer", "parameter", "fixed", "", "Seed of the sensor noise", 1),
        FmuVariable("road_class", "Integer", "parameter", "fixed", "",
                    _choices("Road (ISO 8608 class)", ROAD_CLASSES), 0),
        FmuVariable("road_seed", "Integer", "parameter", "fixed", "", "Seed of the road profile phases", 1),
        FmuVariable("initial_speed", "Real", "parameter", "fixed", "m/s", "Speed at the start, driving straight",
                    20.0),
        FmuVariable("max_substep", "Real", "parameter", "fixed", "s",
                    "Largest internal RK4 sub-step (> 0, <= 0.005 s)", 2.5e-3),
    ]
    return tuple(inputs + outputs + parameters)
