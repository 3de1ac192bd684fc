"""Co-simulation master: the plant FMU and estimator FMUs connected by variable name.

At each communication point t_k (a Gauss-Seidel order that uses the estimator's direct
feedthrough): read the plant's outputs at t_k, let the driver compute the commands, set them
on the plant, set the estimator inputs from the plant outputs of the same names (SPEC 6),
read the estimates, record, then step every FMU from t_k to t_k+1. One plant can feed several
estimator instances (one per observer configuration), which run independently.
"""

from __future__ import annotations

import dataclasses
import time as clock
from pathlib import Path

import pandas as pd

from truck_contact_forces.interface import estimator_variables
from truck_contact_forces.signals import DERIVATIVE_NAMES, FORCE_NAMES, INPUT_NAMES
from truck_plant.interface import COMMANDS, plant_variables
from truck_plant.parameters import load_truck

from .fmu_runner import FmuInstance, FmuLog
from .scenario import Manoeuvre, SpeedDriver

SENSOR_PROFILES = {"ideal": 1, "realistic": 2}
PLANT_OUTPUTS = [v.name for v in plant_variables() if v.causality == "output"]
ESTIMATES = list(FORCE_NAMES) + list(DERIVATIVE_NAMES)


def column_units() -> dict[str, str]:
    """SI unit of every recorded column (estimator columns are prefixed `<observer>.`)."""
    units = {"time": "s"}
    units.update({v.name: v.unit for v in plant_variables()})
    units.update({v.name: v.unit for v in estimator_variables()})
    return units


def run_cosimulation(plant_fmu: Path, estimator_fmu: Path, manoeuvre: Manoeuvre, observers: dict[str, dict],
                     step: float = 0.01, sensors: str = "realistic", sensor_seed: int = 1, road_seed: int = 1,
                     log: FmuLog | None = None, plant_mode: int = 1) -> pd.DataFrame:
    """Run one manoeuvre; `observers` maps a label to estimator parameter values.

    `plant_mode` 2 runs the plant's prescribed_forces mode (the paper's set-up; the manoeuvre
    then only gives the truck and the duration).

    Returns a DataFrame: `time` [s], the plant outputs (measured estimator inputs, `*_true`
    forces, states), the commands, and per observer `<label>.<estimate>` with
    `<label>.estimator_status`. `attrs["units"]` holds the SI unit of every column and
    `attrs["wall_time_s"]` the run time.
    """
    truck = load_truck(manoeuvre.vehicle)
    log = log if log is not None else FmuLog()
    n_steps = int(round(manoeuvre.duration / step))
    plant = FmuInstance(plant_fmu, "plant", log)
    estimators = {label: FmuInstance(estimator_fmu, f"estimator-{label}", log) for label in observers}
    started = clock.perf_counter()
    try:
        plant_out_vrs = plant.value_references(PLANT_OUTPUTS)
        command_names = [name for name, _, _ in COMMANDS]
        command_vrs = plant.value_references(command_names)
        plant.call("setupExperiment", None, 0.0, manoeuvre.duration)
        plant.call("enterInitializationMode")
        plant.set_start_values({"vehicle": manoeuvre.vehicle, "mode": plant_mode,
                                "sensor_profile": SENSOR_PROFILES[sensors],
                                "sensor_seed": sensor_seed, "road_class": manoeuvre.road_class,
                                "road_seed": road_seed, "initial_speed": manoeuvre.speed})
        plant.call("exitInitializationMode")
        vehicle_values = dataclasses.asdict(truck.vehicle)
        estimator_vrs = {}
        for label, fmu in estimators.items():
            fmu.call("setupExperiment", None, 0.0, manoeuvre.duration)
            fmu.call("enterInitializationMode")
            fmu.set_start_values({**vehicle_values, **observers[label]})
            fmu.call("exitInitializationMode")
            estimator_vrs[label] = (fmu.value_references(INPUT_NAMES), fmu.value_references(ESTIMATES),
                                    fmu.value_references(["estimator_status"]))
        input_index = [PLANT_OUTPUTS.index(n) for n in INPUT_NAMES]
        driver = SpeedDriver(truck)
        speed_index = PLANT_OUTPUTS.index("speed")
        rows = []
        for k in range(n_steps + 1):
            t = k * step
            plant_out = plant.call("getReal", plant_out_vrs)
            commands = driver.commands(manoeuvre, t, plant_out[speed_index], step)
            plant.call("setReal", command_vrs, [commands[n] for n in command_names])
            measured = [plant_out[i] for i in input_index]
            row = [t] + list(plant_out) + [commands[n] for n in command_names]
            for label, fmu in estimators.items():
                inputs, outputs, status = estimator_vrs[label]
                fmu.call("setReal", inputs, measured)
                row += list(fmu.call("getReal", outputs)) + list(fmu.call("getInteger", status))
            rows.append(row)
            if k < n_steps:
                plant.call("doStep", t, step)
                for fmu in estimators.values():
                    fmu.call("doStep", t, step)
    finally:
        for fmu in [plant, *estimators.values()]:
            fmu.close()
    columns = ["time"] + PLANT_OUTPUTS + command_names
    for label in observers:
        columns += [f"{label}.{n}" for n in ESTIMATES] + [f"{label}.estimator_status"]
    frame = pd.DataFrame(rows, columns=columns)
    units = column_units()
    frame.attrs["units"] = {c: units.get(c.split(".", 1)[-1], "") for c in columns}
    frame.attrs["wall_time_s"] = clock.perf_counter() - started
    return frame


def estimates_of(frame: pd.DataFrame, label: str) -> pd.DataFrame:
    """The columns of one observer, without its prefix, with `time`."""
    prefix = f"{label}."
    out = frame[[c for c in frame.columns if c.startswith(prefix)]].rename(columns=lambda c: c[len(prefix):])
    out.insert(0, "time", frame["time"].to_numpy())
    return out
