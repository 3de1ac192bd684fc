"""An FMU with the estimator's variables and no numerics: the FMI plumbing cost baseline.

Same variable table as ContactForceEstimator (same inputs, outputs and parameters, read and
written the same way), but do_step does nothing. Used by step_cost.py only.
"""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

from truck_contact_forces.interface import estimator_variables

_VARIABLE_CLASS = {"Real": Real, "Integer": Integer, "Boolean": Boolean}


class EmptyEstimatorShell(Fmi2Slave):
    description = "Benchmark baseline: the estimator's interface without its numerics"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._values = {}
        for var in estimator_variables():
            self._values[var.name] = var.start if var.start is not None else 0
            self.register_variable(
                _VARIABLE_CLASS[var.type](var.name, causality=getattr(Fmi2Causality, var.causality),
                                          variability=getattr(Fmi2Variability, var.variability),
                                          description=var.description,
                                          getter=lambda n=var.name: self._values[n],
                                          setter=lambda value, n=var.name: self._values.__setitem__(n, value)),
                nested=False)

    def do_step(self, current_time, step_size):
        return True
