"""The reference plant as the FMU sees it: mode, sensors and outputs by name (no FMI).

Two modes (SPEC 6.2):

- `dynamics` (1): the truck of `dynamics.py` driven by the commands, on the road of `road.py`;
- `prescribed_forces` (2): the paper's set-up, the estimator's own model with injected forces
  (`prescribed_forces.py`); the commands are ignored.

In both, the estimator inputs pass through the sensor profile of `sensors.py`.
"""

from __future__ import annotations

from truck_contact_forces.parameters import ParameterError
from truck_contact_forces.signals import FORCE_NAMES, INPUT_NAMES

from .dynamics import Commands, TruckPlantModel
from .parameters import load_truck
from .prescribed_forces import PaperScenario, evaluate
from .road import ROAD_CLASSES, RoadProfile
from .sensors import SensorModel

MODE_DYNAMICS, MODE_PRESCRIBED_FORCES = 1, 2
SENSOR_PROFILE_NAMES = {1: "ideal", 2: "realistic"}


class ReferencePlant:
    """One plant instance: `step(t, h, commands)`, then `outputs(commands)` at t + h."""

    def __init__(self, vehicle: str = "road_truck_18t", mode: int = MODE_DYNAMICS, sensor_profile: int = 1,
                 sensor_seed: int = 1, road_class: int = 0, road_seed: int = 1, initial_speed: float = 20.0,
                 max_substep: float = 2.5e-3, start_time: float = 0.0) -> None:
        if mode not in (MODE_DYNAMICS, MODE_PRESCRIBED_FORCES):
            raise ParameterError(f"parameter 'mode' = {mode} is not 1 (dynamics) or 2 (prescribed_forces)")
        if sensor_profile not in SENSOR_PROFILE_NAMES:
            raise ParameterError(f"parameter 'sensor_profile' = {sensor_profile} is not 1 (ideal) or 2 (realistic)")
        if road_class not in ROAD_CLASSES:
            raise ParameterError(f"parameter 'road_class' = {road_class} is not one of {sorted(ROAD_CLASSES)}")
        if not 0.0 < max_substep <= 5e-3:
            raise ParameterError(f"parameter 'max_substep' = {max_substep} s must be > 0 and <= 0.005 s")
        if not 0.0 <= initial_speed <= 60.0:
            raise ParameterError(f"parameter 'initial_speed' = {initial_speed} m/s must be in [0, 60] m/s")
        self.truck = load_truck(vehicle)
        self.mode = mode
        self.sensors = SensorModel(self.truck, SENSOR_PROFILE_NAMES[sensor_profile], sensor_seed)
        self.time = start_time
        if mode == MODE_DYNAMICS:
            self.model = TruckPlantModel(self.truck, RoadProfile(ROAD_CLASSES[road_class], road_seed), max_substep)
            self.model.reset(initial_speed, start_time)
        else:
            self.scenario = PaperScenario(vehicle=vehicle)

    def step(self, t: float, h: float, commands: dict[str, float]) -> None:
        if self.mode == MODE_DYNAMICS:
            self.model.step(h, self._commands(commands))
        self.time = t + h

    def outputs(self, commands: dict[str, float]) -> dict[str, float]:
        """Measured estimator inputs, true forces (`*_true`) and states at the current time."""
        if self.mode == MODE_DYNAMICS:
            exact, truth, states = self.model.measure(self._commands(commands))
        else:
            columns = evaluate(self.scenario, [self.time], self.truck.vehicle)
            exact = {name: float(columns[name][0]) for name in INPUT_NAMES}
            truth = {f"{name}_true": float(columns[f"{name}_true"][0]) for name in FORCE_NAMES}
            states = {"speed": exact["omega_r"] * self.truck.vehicle.r_w_r, "side_slip": 0.0, "roll_angle": 0.0,
                      "pitch_angle": 0.0, "x_position": 0.0, "y_position": 0.0, "yaw_angle": 0.0}
        out = self.sensors.measure(self.time, exact)
        out.update(truth)
        out.update(states)
        return {k: float(v) for k, v in out.items()}

    @staticmethod
    def _commands(commands: dict[str, float]) -> Commands:
        return Commands(delta=commands["steering_cmd"], T_drive_f=commands["T_drive_f"],
                        T_drive_r=commands["T_drive_r"], T_brake_f=max(commands["T_brake_f"], 0.0),
                        T_brake_r=max(commands["T_brake_r"], 0.0))
