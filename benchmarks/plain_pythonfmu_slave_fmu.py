"""A plain pythonfmu slave with the estimator's 16 inputs and outputs: the issue's baseline.

An ordinary `pythonfmu.Fmi2Slave` subclass, as pythonfmu's documentation writes one: each
variable an attribute registered with `register_variable`, no TableSlave, no module scope,
and built by `FmuBuilder.build_FMU` alone (pythonfmu's own binary, no native guard).
`do_step` does nothing. Used by step_cost.py only.

The 16-in/8-out step reads `F_0` .. `F_7`; the extra outputs (three Reals, an Integer and a
Boolean, as the estimator's derivative estimates and diagnostics) serve the extended step.
Registered variables that a step does not read cost nothing.
"""

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

N_INPUTS, N_FORCES, N_DERIVATIVES = 16, 8, 3


class PlainPythonfmuSlave(Fmi2Slave):
    description = "Benchmark baseline: a plain pythonfmu slave with 16 Real inputs and 8 (+3) Real outputs"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for i in range(N_INPUTS):
            setattr(self, f"u_{i}", 0.0)
            self.register_variable(Real(f"u_{i}", causality=Fmi2Causality.input))
        for i in range(N_FORCES):
            setattr(self, f"F_{i}", 0.0)
            self.register_variable(Real(f"F_{i}", causality=Fmi2Causality.output))
        for i in range(N_DERIVATIVES):
            setattr(self, f"D_{i}", 0.0)
            self.register_variable(Real(f"D_{i}", causality=Fmi2Causality.output))
        self.status = 0
        self.register_variable(Integer("status", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self.valid = False
        self.register_variable(Boolean("valid", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))

    def do_step(self, current_time, step_size):
        return True
