"""An FMU with the estimator's variables and no numerics: the FMI plumbing cost baseline.

Same variable table as ContactForceEstimator (same inputs, outputs and parameters, read and
written the same way, through the same `fmu_slave_base.TableSlave` and native guard), but
do_step does nothing. Used by step_cost.py only.
"""

from fmu_slave_base import ModuleScope, TableSlave

_MODULES = ModuleScope.of(__file__)
with _MODULES.active():
    from truck_contact_forces.interface import estimator_variables


class EmptyEstimatorShell(TableSlave):
    description = "Benchmark baseline: the estimator's interface without its numerics"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        variables = estimator_variables()
        self._values = {var.name: var.start if var.start is not None else 0 for var in variables}
        self.register_table(variables, getter=lambda var: (lambda: self._values[var.name]),
                            setter=lambda var: (lambda value: self._values.__setitem__(var.name, value)))

    def do_step(self, current_time, step_size):
        return True
