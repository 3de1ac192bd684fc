"""The reference plant as the FMU sees it: mode, sensors and outputs by name (no FMI).

Two modes (docs/method.md section 6.2):

- `dynamics` (1): the truck of `dynamics.py` driven by the commands, on the road of `road.py`;
- `prescribed_forces` (2): the paper's set-up, the estimator's model with injected forces
  (`prescribed_forces.py`); the commands are ignored.

In both, the estimator inputs pass through the sensor profile of `sensors.py`. What the plant
carries from one step to the next is `PlantState`, a flat vector of floats (`get_state`,
`set_state`, laid out by `truck_contract.state_vector`); the road is fixed by its seed.
"""

from __future__ import annotations

from typing import Annotated, NamedTuple

import numpy as np

from truck_contract.codes import PlantMode
from truck_contract.signals import FORCE_NAMES, INPUT_NAMES
from truck_contract.state_vector import flatten, unflatten

from .dynamics import Commands, MotionState, TruckPlantModel
from .interface import COMMAND_NAMES
from .parameters import load_truck, with_payload
from .prescribed_forces import PaperScenario, evaluate
from .road import RoadProfile
from .sensors import SensorModel, SensorState
from .settings import PlantSettings


class PlantState(NamedTuple):
    """Everything the plant keeps between steps."""

    time: Annotated[float, "s"] = 0.0         # the current time (t + h of the last step)
    motion: MotionState = MotionState()       # the truck's integrator state (dynamics mode; zeros otherwise)
    motion_time: Annotated[float, "s"] = 0.0  # the integrator's clock (dynamics mode)
    sensors: SensorState = SensorState()


class ReferencePlant:
    """One plant instance: `step(t, h, commands)`, then `outputs(commands)` at t + h."""

    def __init__(self, settings: PlantSettings = PlantSettings(), start_time: float = 0.0) -> None:
        self.settings = settings
        self.truck = with_payload(load_truck(settings.vehicle), settings.payload_share, settings.payload_shift)
        self.mode = PlantMode(settings.mode)
        self.sensors = SensorModel(self.truck, settings.sensor_profile, settings.sensor_seed)
        self.time = start_time
        if self.mode == PlantMode.DYNAMICS:
            road = RoadProfile(settings.road_class, settings.road_seed)
            self.model = TruckPlantModel(self.truck, road, settings.max_substep)
            self.model.reset(settings.initial_speed, start_time)
        else:
            self.scenario = PaperScenario(vehicle=settings.vehicle)

    def get_state(self) -> list[float]:
        """The state as the flat floats of `PlantState`."""
        if self.mode == PlantMode.DYNAMICS:
            motion, motion_time = MotionState(*map(float, self.model.state)), self.model.time
        else:
            motion, motion_time = MotionState(), 0.0
        return flatten(PlantState(self.time, motion, motion_time, self.sensors.get_state()))

    def set_state(self, values) -> None:
        """Restore a state of `get_state` (floats as many as it has); ValueError, naming the value, if it is not one."""
        state = unflatten(PlantState(), [float(v) for v in values])
        self.sensors.set_state(state.sensors)
        if self.mode == PlantMode.DYNAMICS:
            self.model.state, self.model.time = np.array(state.motion), state.motion_time
        self.time = state.time

    def step(self, t: float, h: float, commands: dict[str, float]) -> None:
        if self.mode == PlantMode.DYNAMICS:
            self.model.step(h, self._commands(commands))
        self.time = t + h

    def outputs(self, commands: dict[str, float]) -> dict[str, float]:
        """Measured estimator inputs, true forces (`*_true`) and states at the current time."""
        if self.mode == PlantMode.DYNAMICS:
            exact, truth, states = self.model.measure(self._commands(commands))
        else:
            columns = evaluate(self.scenario, [self.time], self.truck.vehicle)
            exact = {name: float(columns[name][0]) for name in INPUT_NAMES}
            truth = {f"{name}_true": float(columns[f"{name}_true"][0]) for name in FORCE_NAMES}
            states = {"speed": float(columns["speed"][0]), "side_slip": 0.0, "roll_angle": 0.0,
                      "pitch_angle": 0.0, "x_position": 0.0, "y_position": 0.0, "yaw_angle": 0.0}
        out = self.sensors.measure(self.time, exact)
        out.update(truth)
        out.update(states)
        return {k: float(v) for k, v in out.items()}

    @staticmethod
    def _commands(commands: dict[str, float]) -> Commands:
        steering_cmd, T_drive_f, T_drive_r, T_brake_f, T_brake_r = (commands[name] for name in COMMAND_NAMES)
        return Commands(delta=steering_cmd, T_drive_f=T_drive_f, T_drive_r=T_drive_r,
                        T_brake_f=max(T_brake_f, 0.0), T_brake_r=max(T_brake_r, 0.0))
