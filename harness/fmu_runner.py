"""Run the estimator FMU through FMPy's FMU2Slave on a table of input signals.

`run_estimator_fmu` is a small co-simulation master for one FMU: at each sample time it sets
the 16 inputs, reads the outputs (the estimator has direct feedthrough, so these are the
estimates for those inputs) and then calls fmi2DoStep to the next sample time. Messages the
FMU logs are collected in an `FmuLog`. An FMI call that fails raises `FmuRunError` with the
FMU's own messages, so the user sees why.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CoSimulation, fmi2False, fmi2True)
from fmpy import calloc, free
from ctypes import byref

from truck_contact_forces.signals import DERIVATIVE_NAMES, FORCE_NAMES, INPUT_NAMES

STATUS_LABELS = ("ok", "warning", "discard", "error", "fatal", "pending")


class FmuRunError(RuntimeError):
    """An FMI call failed; the message includes what the FMU logged."""


@dataclass
class FmuLog:
    """Messages logged by FMU instances: (instance, status label, category, message)."""

    messages: list[tuple[str, str, str, str]] = field(default_factory=list)

    def __call__(self, component, instance_name, status, category, message) -> None:
        label = STATUS_LABELS[status] if 0 <= status < len(STATUS_LABELS) else str(status)
        decode = lambda b: b.decode("utf-8", "replace") if isinstance(b, bytes) else str(b)
        self.messages.append((decode(instance_name), label, decode(category), decode(message)))

    def text(self) -> str:
        return "\n".join(f"[{status}] {instance}: {message}" for instance, status, _, message in self.messages)


class FmuInstance:
    """An instantiated FMI 2.0 Co-Simulation FMU with access to its variables by name."""

    def __init__(self, fmu_path: str | Path, instance_name: str, log: FmuLog | None = None,
                 unzip_directory: str | None = None, logging_on: bool = True,
                 resource_location: str | None = None) -> None:
        """Extract (unless `unzip_directory`) and instantiate; `resource_location` replaces
        FMPy's `file:///.../resources` URI (FMI 2.0.5 also allows `file:/...`)."""
        fmu_path = Path(fmu_path)
        if not fmu_path.is_file():
            raise FileNotFoundError(f"FMU not found: {fmu_path} (build it with `python build_fmu.py`)")
        self.model_description = read_model_description(str(fmu_path))
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self.unzip_directory = unzip_directory or extract(str(fmu_path))
        self.log = log if log is not None else FmuLog()
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self.log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(byref(self._callbacks))
        except ImportError:  # older FMPy: messages arrive unformatted
            pass
        self.slave = FMU2Slave(guid=self.model_description.guid, unzipDirectory=self.unzip_directory,
                               modelIdentifier=self.model_description.coSimulation.modelIdentifier,
                               instanceName=instance_name)
        if resource_location is None:
            self.slave.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        else:
            self.slave.callbacks = self._callbacks
            self.slave.component = self.slave.fmi2Instantiate(
                instance_name.encode(), fmi2CoSimulation, self.model_description.guid.encode(),
                resource_location.encode(), byref(self._callbacks), fmi2False, fmi2True if logging_on else fmi2False)
            if self.slave.component is None:
                raise FmuRunError(f"fmi2Instantiate returned NULL\nFMU log:\n{self.log.text()}")

    def value_references(self, names) -> list[int]:
        missing = [n for n in names if n not in self.variables]
        if missing:
            raise KeyError(f"{self.model_description.modelName} has no variables {missing}")
        return [self.variables[n].valueReference for n in names]

    def set_start_values(self, values: dict) -> None:
        """Set parameters/inputs by name, each with the setter of its FMI type."""
        for name, value in values.items():
            vr = self.value_references([name])
            kind = self.variables[name].type
            if kind == "Real":
                self.slave.setReal(vr, [float(value)])
            elif kind == "Integer":
                self.slave.setInteger(vr, [int(value)])
            elif kind == "Boolean":
                self.slave.setBoolean(vr, [bool(value)])
            elif kind == "String":
                self.slave.setString(vr, [str(value)])
            else:
                raise TypeError(f"cannot set {kind} variable {name}")

    def call(self, function: str, *args):
        """Call an FMU2Slave method; on failure raise FmuRunError with the FMU's messages."""
        try:
            return getattr(self.slave, function)(*args)
        except FMICallException as exc:
            raise FmuRunError(f"{exc}\nFMU log:\n{self.log.text()}") from exc

    def close(self) -> None:
        try:
            self.slave.terminate()
        except FMICallException:
            pass
        self.slave.freeInstance()


def run_estimator_fmu(fmu_path: str | Path, signals: pd.DataFrame, start_values: dict | None = None,
                      log: FmuLog | None = None) -> pd.DataFrame:
    """Simulate the estimator FMU on `signals` (`time` [s] + the 16 inputs of SPEC 6.1).

    The communication points are the sample times of `signals`. Returns a DataFrame with
    `time` [s], the eight forces [N], the derivative estimates [rad/s2], `estimator_status`
    and `estimate_valid`, each row the FMU's outputs for that row's inputs.
    """
    time = signals["time"].to_numpy(dtype=float)
    inputs = signals[list(INPUT_NAMES)].to_numpy(dtype=float)
    fmu = FmuInstance(fmu_path, "estimator", log)
    try:
        input_vrs = fmu.value_references(INPUT_NAMES)
        real_outputs = list(FORCE_NAMES) + list(DERIVATIVE_NAMES)
        real_vrs = fmu.value_references(real_outputs)
        status_vr, valid_vr = fmu.value_references(["estimator_status", "estimate_valid"])
        fmu.call("setupExperiment", None, float(time[0]), float(time[-1]))
        fmu.call("enterInitializationMode")
        fmu.set_start_values(start_values or {})
        fmu.call("setReal", input_vrs, inputs[0].tolist())
        fmu.call("exitInitializationMode")
        reals = np.empty((time.size, len(real_outputs)))
        status = np.empty(time.size, dtype=int)
        valid = np.empty(time.size, dtype=bool)
        for k, t in enumerate(time):
            fmu.call("setReal", input_vrs, inputs[k].tolist())
            reals[k] = fmu.call("getReal", real_vrs)
            status[k], = fmu.call("getInteger", [status_vr])
            valid[k], = fmu.call("getBoolean", [valid_vr])
            if k + 1 < time.size:
                fmu.call("doStep", float(t), float(time[k + 1] - t))
    finally:
        fmu.close()
    result = pd.DataFrame(reals, columns=real_outputs)
    result.insert(0, "time", time)
    result["estimator_status"] = status
    result["estimate_valid"] = valid
    return result
