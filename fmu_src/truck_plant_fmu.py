"""`TruckPlant`: FMI 2.0 Co-Simulation wrapper of the reference plant (truck_plant core).

Thin: registers the variables of `truck_plant.interface`, passes the commands to the core,
steps it, and copies the measured signals, the true forces and the states out. Outputs after
fmi2DoStep(t, h) are those at t + h (no direct feedthrough). Errors (unknown truck, a bad
parameter, a diverging state) are logged and make fmi2DoStep return fmi2Discard.
"""

from __future__ import annotations

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from truck_plant.interface import COMMANDS, plant_variables
from truck_plant.plant import ReferencePlant

_VARIABLE_CLASS = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}


class TruckPlant(Fmi2Slave):
    author = "truck-contact-forces project"
    description = ("Reference two-axle truck for validating the contact-force estimator: planar and "
                   "wheel dynamics, Magic Formula tyres, axle and body roll, ISO 8608 road, CAN sensors")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)
        self._values = {}
        self._plant = None
        self._failed = False
        for var in plant_variables():
            self._values[var.name] = var.start if var.start is not None else 0.0
            setter = None if var.causality == "output" else \
                (lambda value, n=var.name: self._values.__setitem__(n, value))
            self.register_variable(
                _VARIABLE_CLASS[var.type](var.name, causality=getattr(Fmi2Causality, var.causality),
                                          variability=getattr(Fmi2Variability, var.variability),
                                          description=var.description,
                                          getter=lambda n=var.name: self._values[n], setter=setter),
                nested=False)

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._start_time = float(start_time)

    def exit_initialization_mode(self):
        v = self._values
        try:
            self._plant = ReferencePlant(vehicle=str(v["vehicle"]), mode=int(v["mode"]),
                                         sensor_profile=int(v["sensor_profile"]), sensor_seed=int(v["sensor_seed"]),
                                         road_class=int(v["road_class"]), road_seed=int(v["road_seed"]),
                                         initial_speed=float(v["initial_speed"]),
                                         max_substep=float(v["max_substep"]),
                                         start_time=getattr(self, "_start_time", 0.0))
            self._values.update(self._plant.outputs(self._commands()))
        except Exception as exc:  # a bad parameter: reported, the instance stays usable
            self._plant = None
            self.log(f"TruckPlant cannot run: {exc}", Fmi2Status.error)

    def do_step(self, current_time, step_size):
        if self._plant is None:
            self.log(f"t = {current_time:g} s: plant not initialised (see the first error message)", Fmi2Status.error)
            return False
        try:
            commands = self._commands()
            self._plant.step(current_time, step_size, commands)
            self._values.update(self._plant.outputs(commands))
            return True
        except Exception as exc:
            self.log(f"t = {current_time:g} s: plant step failed: {exc}", Fmi2Status.error)
            return False

    def _commands(self):
        return {name: float(self._values[name]) for name, _, _ in COMMANDS}
