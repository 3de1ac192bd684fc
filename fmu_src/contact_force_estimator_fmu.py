"""`ContactForceEstimator`: FMI 2.0 Co-Simulation wrapper of the truck_contact_forces core.

Thin by design: it registers the variables of `truck_contact_forces.interface`, copies the
inputs into the core, and copies the forces out. The physics is in the core (docs/method.md
sections 3-5).

Timing (direct feedthrough): the forces read at a communication point are the estimates for
the inputs set at that point. After fmi2SetReal on an input, the next fmi2GetReal evaluates
the core for the current time; fmi2DoStep(t, h) commits the sample at t (evaluating it if the
inputs were not read back) and advances the clock to t + h, where the outputs hold their
values until new inputs arrive. A master that reads outputs right after doStep (FMPy's
simulate_fmu) therefore records at t + h the estimate from the inputs at t.

Errors: a parameter out of range makes fmi2ExitInitializationMode return fmi2Error, with a
message naming every bad parameter; an unexpected Python exception in any call is logged and
returned as fmi2Error by the FMU's native guard (`native/fmi2_guard.c`), which keeps the
instance in the error state until fmi2Reset. Bad signals are not errors: a non-finite input,
steering beyond delta_max or standstill hold the affected forces, set a bit of
`estimator_status` and log a warning (see `truck_contract.signals.Status`).

FMU state: fmi2GetFMUstate saves the variables, the flags and the estimator's flat state vector; the
bytes are those of the native FMU (`truck_contact_forces.fmu_state`), so a state moves between them.

Cost: a master calls fmi2SetReal on the inputs, fmi2GetReal on the outputs and fmi2DoStep
every step. The first two take a fast path here (`set_real`, `get_real`: one Python call per
FMI call, instead of pythonfmu's loop calling one accessor per variable); other variables go
through the registered accessors. benchmarks/step_cost.py measures the step.
"""

from __future__ import annotations

import math

from pythonfmu.enums import Fmi2Status
from pythonfmu.default_experiment import DefaultExperiment

from fmu_slave_base import ModuleScope, TableSlave, restored_variable

_MODULES = ModuleScope.of(__file__)
with _MODULES.active():  # this FMU's own copy of the project's packages
    from truck_contract import __version__
    from truck_contract.codes import LateralMode, Observer
    from truck_contract.parameter_fields import ParameterError
    from truck_contract.signals import ADAPTED_NAMES, DERIVATIVE_NAMES, FORCE_NAMES, INPUT_NAMES, INPUTS, Status
    from truck_contract.state_bytes import StateBytesError
    from truck_contact_forces import fmu_state
    from truck_contact_forces.estimator import ContactForceEstimator as EstimatorCore, EstimatorState
    from truck_contract.state_vector import slots as state_slots
    from truck_contact_forces.springs import static_roll_damping_ratio
    from truck_contact_forces.interface import DEFAULT_EXPERIMENT, estimator_variables, parameters_from_fmu_values
    from truck_contact_forces.settings import levant_bound

_INITIAL_OUTPUT = {"Real": 0.0, "Integer": 0, "Boolean": False}
_REAL_OUTPUT_NAMES = FORCE_NAMES + DERIVATIVE_NAMES + ADAPTED_NAMES
_VECTOR_SLOTS = [name for name, _ in state_slots(EstimatorState(), "x")]
_STATUS_AT, _BAD_INPUTS_AT = _VECTOR_SLOTS.index("x.status"), _VECTOR_SLOTS.index("x.bad_inputs")


class ContactForceEstimator(TableSlave):
    author = "truck-contact-forces project"
    version = __version__
    description = ("Virtual sensor of the eight truck tyre contact forces (front/rear longitudinal and "
                   "lateral, four vertical) from CAN-bus signals, air-spring forces and axle "
                   "accelerometers, by sliding-mode unknown-input observers (Khemoudj, Imine, Djemai, "
                   "IEEE CCA 2009)")
    STATE_LAYOUT = fmu_state.LAYOUT  # the native FMU's too

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.default_experiment = DefaultExperiment(**DEFAULT_EXPERIMENT)
        self._inputs = [0.0] * len(INPUT_NAMES)
        self._outputs = (0.0,) * len(_REAL_OUTPUT_NAMES)  # the Real outputs, order of _REAL_OUTPUT_NAMES
        self._values = {}          # parameters and the other outputs by name
        self._core = None
        self._time = 0.0           # current communication point [s]
        self._dirty = True         # inputs changed since the core was last evaluated
        self._committed_status = 0
        self._committed_bad_inputs = ()
        variables = estimator_variables()
        for var in variables:
            if var.causality == "input":
                self._inputs[INPUT_NAMES.index(var.name)] = var.start
            elif var.name not in _REAL_OUTPUT_NAMES:
                self._values[var.name] = _INITIAL_OUTPUT[var.type] if var.causality == "output" else var.start
        self.register_table(variables, self._getter, self._setter)
        self._variables = variables  # by value reference
        # For the fast paths: value reference -> position in _inputs, and in _outputs.
        vr_of = {var.name: vr for vr, var in self.vars.items()}
        self._input_position = {vr_of[name]: i for i, name in enumerate(INPUT_NAMES)}
        self._output_position = {vr_of[name]: i for i, name in enumerate(_REAL_OUTPUT_NAMES)}
        self._input_vrs, self._output_vrs = frozenset(self._input_position), frozenset(self._output_position)

    # FMU state: the values of truck_contact_forces.fmu_state, the native FMU's layout -------------------

    def _state_values(self) -> list[float]:
        values = [float(self._time)]
        for var in self._variables:
            if var.causality == "input":
                values.append(float(self._inputs[INPUT_NAMES.index(var.name)]))
            elif var.name in _REAL_OUTPUT_NAMES:
                values.append(float(self._outputs[_REAL_OUTPUT_NAMES.index(var.name)]))
            else:
                values.append(float(self._values[var.name]))
        bad = sum(1 << INPUT_NAMES.index(name) for name in self._committed_bad_inputs)
        values += [float(self._dirty), float(self._core is not None), float(self._committed_status), float(bad)]
        n = self.STATE_LAYOUT.value_count - len(values)
        return values + (self._core.get_state() if self._core is not None else [0.0] * n)

    @classmethod
    def _restored(cls, values: list[float], current=None) -> dict:
        variables, position = estimator_variables(), 1
        inputs, outputs, named = [0.0] * len(INPUT_NAMES), [0.0] * len(_REAL_OUTPUT_NAMES), {}
        for var, value in zip(variables, values[1:]):
            value = restored_variable(var, value)
            if var.causality == "input":
                inputs[INPUT_NAMES.index(var.name)] = value
            elif var.name in _REAL_OUTPUT_NAMES:
                outputs[_REAL_OUTPUT_NAMES.index(var.name)] = value
            else:
                named[var.name] = value
        position += len(variables)
        dirty, core_ready, status, bad = values[position:position + 4]
        if dirty not in (0.0, 1.0) or core_ready not in (0.0, 1.0):
            raise StateBytesError("a flag that is not 0 or 1")
        vector = cls.STATE_LAYOUT.value_count - position - 6  # the state after and before the last sample
        x, before = values[position + 6:position + 6 + vector // 2], values[position + 6 + vector // 2:]
        codes = [(status, 2 ** 31), (bad, 2 ** len(INPUT_NAMES))] + [
            (part[_STATUS_AT], 2 ** 31) for part in (x, before)] + [(part[_BAD_INPUTS_AT], 2 ** len(INPUT_NAMES))
                                                                  for part in (x, before)]
        if not all(value == int(value) and 0 <= value < end for value, end in codes):
            raise StateBytesError("a status or an input mask that is not one of this FMU")
        core = None
        if core_ready:
            try:
                core = EstimatorCore(*parameters_from_fmu_values(named))
            except ParameterError as exc:
                raise StateBytesError(f"parameters out of their ranges: {exc}") from None
            core.set_state(values[position + 4:])
        return {"_time": values[0], "_inputs": inputs, "_outputs": tuple(outputs), "_values": named,
                "_dirty": bool(dirty), "_core": core, "_committed_status": int(status),
                "_committed_bad_inputs": tuple(n for i, n in enumerate(INPUT_NAMES) if int(bad) >> i & 1)}

    def _getter(self, var):
        if var.causality == "input":
            index = INPUT_NAMES.index(var.name)
            return lambda: self._inputs[index]
        if var.name in _REAL_OUTPUT_NAMES:
            index = _REAL_OUTPUT_NAMES.index(var.name)
            return lambda: self._real_output(index)
        if var.causality == "output":
            return lambda: self._output(var.name)
        return lambda: self._values[var.name]

    def _setter(self, var):
        if var.causality == "input":
            index = INPUT_NAMES.index(var.name)
            return lambda value: self._set_input(index, value)
        if var.causality == "output":
            return None
        return lambda value: self._values.__setitem__(var.name, value)

    # FMI entry points ------------------------------------------------------------------------

    def set_real(self, vrs, values):
        """fmi2SetReal; errors are logged (TableSlave)."""
        self._set("fmi2SetReal", self._set_real, vrs, values)

    def _set_real(self, vrs, values):
        if not self._input_vrs.issuperset(vrs):  # parameters (or an error to report): the registered setters
            return super().set_real(vrs, values)
        inputs, position = self._inputs, self._input_position
        for vr, value in zip(vrs, values):
            inputs[position[vr]] = value
        if vrs:
            self._dirty = True

    def get_real(self, vrs):
        """fmi2GetReal; errors are logged and give NaN (TableSlave)."""
        return self._get("fmi2GetReal", self._get_real, vrs, math.nan)

    def _get_real(self, vrs):
        if not self._output_vrs.issuperset(vrs):  # inputs, parameters (or an error): the registered getters
            return super().get_real(vrs)
        self._evaluate_if_dirty()
        outputs, position = self._outputs, self._output_position
        return [outputs[position[vr]] for vr in vrs]

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self._time = float(start_time)

    def exit_initialization_mode(self):
        try:
            self._core = EstimatorCore(*parameters_from_fmu_values(self._values))
        except ParameterError as exc:
            self._values["estimator_status"] = Status.PARAMETER_ERROR
            self.log(f"ContactForceEstimator cannot run: {exc}. Correct the parameters, then call "
                     "fmi2Reset or instantiate again.", Fmi2Status.error)
            return
        settings = self._core.settings
        if settings.observer != Observer.FIRST_ORDER:
            kalman = settings.observer == Observer.KALMAN_YAW  # the yaw rate has its Kalman differentiator
            gains, yaw, wheels, differentiator = settings.gains, settings.yaw, settings.wheels, settings.kalman
            bounds = ", ".join(f"{name} {levant_bound(a, l):.3g} rad/s3" for name, a, l in
                               list(zip(("yaw_rate", "omega_f", "omega_r"), gains.alpha, gains.lambda_))[kalman:])
            text = f"super-twisting gains satisfy Levant's condition for |d2x/dt2| up to: {bounds}"
            if kalman:
                model = (f"single-track model, noise_yaw_model {yaw.noise_yaw_model:g} rad/s2" if yaw.yaw_model
                         else "no single-track model")
                if wheels.wheel_model:
                    text = (f"Kalman filters with the torques and a tyre model (q_wheel_model {wheels.q_wheel_model:g}"
                            f" 1/s3, q_wheel_model_bias {wheels.q_wheel_model_bias:g} 1/s, noise_T "
                            f"{wheels.noise_T:g} N.m, noise_omega {wheels.noise_omega:g} rad/s)")
                text = (f"yaw rate: Kalman differentiator (q_r {differentiator.q_r:g} rad2/s7, noise_r "
                        f"{differentiator.noise_r:g} rad/s; {model}); wheel speeds: {text}")
            self.log(text, Fmi2Status.ok)
        self.log(self._spring_tracking_text(), Fmi2Status.ok)
        self.log(self._lateral_text(), Fmi2Status.ok)
        self._dirty = True

    def _lateral_text(self) -> str:
        """The start-up message on the lateral forces (docs/method.md sections 5.2 and 5.8)."""
        settings = self._core.settings
        lateral = settings.lateral
        if settings.lateral_mode == LateralMode.PAPER:
            return "lateral forces: the paper's a_x and yaw equations (lateral_mode 1, no filter)"
        if not lateral.lateral_filter:
            return "lateral forces: the a_y and yaw balance, as it comes (lateral_filter off)"
        return (f"lateral forces: the a_y and yaw balance, each axle's as its load times a smooth force-to-load "
                f"ratio (q_lateral_filter {lateral.q_lateral_filter:g} 1/s3, noise_a_y {lateral.noise_a_y:g} m/s2)")

    def _spring_tracking_text(self) -> str:
        """The start-up message on the spring forces (docs/method.md section 5.6)."""
        tracking, vehicle = self._core.settings.springs, self._core.vehicle
        if not tracking.spring_tracking:
            return "spring forces: read as they come (spring_tracking off)"
        roll = (f"body roll mode {vehicle.body_roll_frequency:g} Hz, damping ratio "
                f"{static_roll_damping_ratio(vehicle):.3g} at the parameters' spring loads"
                if vehicle.body_roll_frequency > 0.0 else "no body roll mode")
        axles = (f"the axle accelerometers between frames, springs at {vehicle.spring_frequency_f:g} / "
                 f"{vehicle.spring_frequency_r:g} Hz" if vehicle.spring_frequency_f > 0.0 or vehicle.spring_frequency_r > 0.0
                 else "no axle accelerometers (spring frequencies 0)")
        pitch = (f"the body's heave and pitch on both axles, I_y_s {vehicle.I_y_s:g} kg.m2" if vehicle.I_y_s > 0.0
                 else "each axle's springs carry a body of their own (I_y_s 0)")
        return (f"spring forces: tracked between their frames (noise_F_s {tracking.noise_F_s:g} N); {roll}; {axles}; "
                f"{pitch}")

    def do_step(self, current_time, step_size):
        if self._core is None:
            raise RuntimeError("fmi2DoStep before fmi2ExitInitializationMode")
        if self._dirty or not self._core.has_sample_at(current_time):
            self._evaluate(current_time)
        self._log_status_changes(current_time)
        self._time = current_time + step_size
        return True

    # Helpers ---------------------------------------------------------------------------------

    def _condition_detail(self, bit):
        """The signal values behind a status bit, for the log message."""
        value = lambda name: float(self._inputs[INPUT_NAMES.index(name)])
        settings = self._core.settings
        if bit == Status.INPUT_NOT_FINITE:
            return ", ".join(f"{n} = {value(n)} {INPUTS[INPUT_NAMES.index(n)].unit}, limit "
                             f"{INPUTS[INPUT_NAMES.index(n)].limit:g}" for n in self._core.bad_inputs)
        if bit == Status.STEERING_OUT_OF_RANGE:
            return f"delta = {value('delta'):.4g} rad, delta_max = {settings.limits.delta_max:.4g} rad"
        if bit == Status.STANDSTILL:
            return (f"omega_f = {value('omega_f'):.4g} rad/s, omega_r = {value('omega_r'):.4g} rad/s, "
                    f"v_standstill = {settings.limits.v_standstill:.4g} m/s")
        return f"delta = {value('delta'):.4g} rad, delta_min = {settings.limits.delta_min:.4g} rad"

    def _set_input(self, index, value):
        self._inputs[index] = value
        self._dirty = True

    def _evaluate_if_dirty(self):
        """Direct feedthrough: outputs read after new inputs are the core's for the current time."""
        if self._dirty and self._core is not None:
            self._evaluate(self._time)

    def _output(self, name):
        self._evaluate_if_dirty()
        return self._values[name]

    def _real_output(self, index):
        self._evaluate_if_dirty()
        return self._outputs[index]

    def _evaluate(self, t):
        core = self._core
        self._outputs = core.update(t, self._inputs) + core.derivatives + core.adapted
        status = core.status
        self._values["estimator_status"] = status
        self._values["estimate_valid"] = (status & Status.INVALID) == 0
        self._dirty = False

    def _log_status_changes(self, t):
        core = self._core
        previous, current = self._committed_status, core.status
        if current == previous and core.bad_inputs == self._committed_bad_inputs:
            return  # nothing started or ended: the usual step
        for bit in Status.LOGGED:
            started, ended = (current & bit) and not (previous & bit), (previous & bit) and not (current & bit)
            if bit == Status.INPUT_NOT_FINITE and current & bit and core.bad_inputs != self._committed_bad_inputs:
                started = True
            if started:
                self.log(f"t = {t:g} s: {Status.DESCRIPTIONS[bit]} ({self._condition_detail(bit)})",
                         Fmi2Status.warning)
            elif ended:
                self.log(f"t = {t:g} s: cleared: {Status.DESCRIPTIONS[bit]}", Fmi2Status.ok)
        self._committed_status = current
        self._committed_bad_inputs = core.bad_inputs
