"""`TruckPlant`: FMI 2.0 Co-Simulation wrapper of the reference plant (truck_plant core).

Thin: registers the variables of `truck_plant.interface`, passes the commands to the core,
steps it, and copies the measured signals, the true forces and the states out. Outputs after
fmi2DoStep(t, h) are those at t + h (no direct feedthrough).

Errors: an unknown truck or a bad parameter makes fmi2ExitInitializationMode return fmi2Error
with the reason; a state that leaves its valid range makes fmi2DoStep return fmi2Discard (the
step is not taken: retry with a smaller step or stop). FMU state saves the plant's integrator
state, road and sensor generators (`fmu_slave_base.TableSlave`).
"""

from __future__ import annotations

import dataclasses

from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from fmu_slave_base import ModuleScope, TableSlave
from fmu_state_format import StateFormatError

_MODULES = ModuleScope.of(__file__)
with _MODULES.active():  # this FMU's own copy of the project's packages
    from truck_contract import __version__
    from truck_contract.parameter_fields import ParameterError
    from truck_plant.interface import COMMAND_NAMES, command_errors, plant_variables
    from truck_plant.plant import ReferencePlant
    from truck_plant.settings import PlantSettings


class TruckPlant(TableSlave):
    author = "truck-contact-forces project"
    description = ("Reference two-axle truck for validating the contact-force estimator: planar and "
                   "wheel dynamics, Magic Formula tyres, axle and body roll, ISO 8608 road, CAN sensors")
    version = __version__
    MODULE_SCOPE = _MODULES
    STATE_ATTRIBUTES = ("_values", "_plant", "_start_time")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)
        self._values = {}
        self._plant = None
        self._start_time = 0.0
        variables = plant_variables()
        for var in variables:
            self._values[var.name] = var.start if var.start is not None else 0.0
        self.register_table(variables, getter=lambda var: (lambda: self._values[var.name]),
                            setter=lambda var: None if var.causality == "output" else
                            (lambda value: self._values.__setitem__(var.name, value)))

    @classmethod
    def check_restored_attributes(cls, attributes):
        """A decoded state's plant must be the one its parameter values configure (TableSlave)."""
        plant = attributes["_plant"]
        if plant is None:
            return
        values = attributes["_values"]
        try:
            settings = PlantSettings(**{f.name: values[f.name] for f in dataclasses.fields(PlantSettings)})
            fresh = ReferencePlant(settings)
        except (ParameterError, KeyError, TypeError, ValueError) as exc:
            raise StateFormatError(f"the state's parameter values do not build a plant: {exc}") from None
        same = (type(plant) is ReferencePlant and plant.settings == settings and plant.mode == fresh.mode
                and plant.truck == fresh.truck and plant.sensors.profile == fresh.sensors.profile
                and plant.sensors.table == fresh.sensors.table)
        if same and hasattr(fresh, "model"):
            model, expected = getattr(plant, "model", None), fresh.model
            same = (type(model) is type(expected) and model.max_substep == expected.max_substep
                    and type(model.road) is type(expected.road)
                    and (model.road.road_class, model.road.seed, model.road.n_components)
                    == (expected.road.road_class, expected.road.seed, expected.road.n_components)
                    and getattr(model.state, "shape", None) == expected.state.shape)
        if not same:
            raise StateFormatError("the state's plant is not the one its parameter values configure")

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = float(start_time)

    def exit_initialization_mode(self):
        v = self._values
        try:
            settings = PlantSettings(**{f.name: v[f.name] for f in dataclasses.fields(PlantSettings)})
            self._plant = ReferencePlant(settings, start_time=self._start_time)
        except ParameterError as exc:  # an unknown truck or a parameter out of range
            self.log(f"TruckPlant cannot run: {exc}. Correct the parameters, then call fmi2Reset or "
                     "instantiate again.", Fmi2Status.error)
            return
        self._values.update(self._plant.outputs(self._commands()))

    def do_step(self, current_time, step_size):
        if self._plant is None:
            raise RuntimeError("fmi2DoStep before fmi2ExitInitializationMode")
        commands = self._commands()
        errors = command_errors(commands)
        if errors:
            self.log(f"t = {current_time:g} s: plant step not taken: {'; '.join(errors)}", Fmi2Status.error)
            return False
        try:
            self._plant.step(current_time, step_size, commands)
        except FloatingPointError as exc:
            self.log(f"t = {current_time:g} s: plant step not taken: {exc}", Fmi2Status.discard)
            return False
        except ValueError as exc:  # a step too long for max_substep
            self.log(f"t = {current_time:g} s: plant step not taken: {exc}", Fmi2Status.error)
            return False
        self._values.update(self._plant.outputs(commands))
        return True

    def _commands(self):
        return {name: float(self._values[name]) for name in COMMAND_NAMES}
