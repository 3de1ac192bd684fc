"""Co-simulation master: the plant FMU and estimator FMUs connected by variable name.

At each communication point t_k (a Gauss-Seidel order that uses the estimator's direct
feedthrough): read the plant's outputs at t_k, let the driver compute the commands, set them
on the plant, set each estimator input from the plant output of the same name (as the SSP
connects them), read the estimates, record, then step every FMU from t_k to t_k+1. One plant
can feed several estimator instances (one per observer configuration), which run
independently. Names, types and units come from the FMUs' model descriptions.

`input_scales` multiplies estimator inputs between the plant and the estimators (a sensor's
gain error: 1.02 on `yaw_rate` reads 2 % high) and `input_offsets` adds a constant to them (a
sensor bias: a steering-angle offset on `delta` [rad], a gyro bias on `yaw_rate` [rad/s]): an
estimator receives scale x measured + offset; the recorded plant outputs stay true.
`plant_parameters` sets further plant parameters by name. A master of many runs gives its
`FmuInstances` (the FMUs extracted once, instances reset between runs); without, each run makes
its instances and closes them.
"""

from __future__ import annotations

import dataclasses
import time as clock
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from truck_contract.codes import PlantMode, SensorProfile
from truck_contract.constants import GRAVITY
from truck_contract.signals import FORCE_NAMES, INPUT_NAMES
from truck_plant.interface import COMMAND_NAMES
from truck_plant.parameters import load_truck, with_payload

from .fmu_runner import FmuInstance, FmuInstances, FmuLog, FmuRunError
from .scenario import Manoeuvre, SpeedDriver


@dataclass
class _Estimator:
    """One estimator instance and its connections."""

    label: str
    fmu: FmuInstance
    write_inputs: object   # sets the inputs from the plant outputs of the same names
    read_outputs: object
    outputs: list[str]
    input_positions: list[int]  # index of each input among the plant outputs
    scales: list[float]         # each input multiplied by (a gain error) [-]
    offsets: list[float]        # then added to each input (a sensor bias), in the input's unit


def _start_plant(plant: FmuInstance, manoeuvre: Manoeuvre, sensors: SensorProfile, sensor_seed: int,
                 road_seed: int, mode: PlantMode, parameters: dict) -> None:
    plant.require("a plant", COMMAND_NAMES, INPUT_NAMES + ("speed",))
    plant.initialise(0.0, manoeuvre.duration, {
        "vehicle": manoeuvre.vehicle, "mode": int(mode), "sensor_profile": int(sensors),
        "sensor_seed": sensor_seed, "road_class": manoeuvre.road_class, "road_seed": road_seed,
        "initial_speed": manoeuvre.speed, **parameters})


def _start_estimator(fmu: FmuInstance, label: str, start_values: dict, plant_outputs: list[str],
                     duration: float, input_scales: dict[str, float], input_offsets: dict[str, float]) -> _Estimator:
    fmu.require("an estimator", INPUT_NAMES, FORCE_NAMES)
    inputs, outputs = fmu.names("input"), fmu.names("output")
    unconnected = [name for name in inputs if name not in plant_outputs]
    if unconnected:
        raise FmuRunError(f"the plant has no outputs for the estimator inputs {unconnected}")
    for what, given in (("scale factors", input_scales), ("offsets", input_offsets)):
        unknown = sorted(set(given) - set(inputs))
        if unknown:
            raise FmuRunError(f"{what} for {unknown}, which are not estimator inputs; its inputs: {', '.join(inputs)}")
    fmu.initialise(0.0, duration, start_values)
    return _Estimator(label, fmu, fmu.writer(inputs), fmu.reader(outputs), outputs,
                      [plant_outputs.index(name) for name in inputs], [input_scales.get(name, 1.0) for name in inputs],
                      [input_offsets.get(name, 0.0) for name in inputs])


def _units(plant: FmuInstance, estimators: list[_Estimator], columns: list[str]) -> dict[str, str]:
    """SI unit of every recorded column, from the model descriptions (`<label>.<name>` for estimates)."""
    units = {"time": "s", **{name: v.unit or "" for name, v in plant.variables.items()}}
    for estimator in estimators:
        units.update({f"{estimator.label}.{name}": estimator.fmu.variables[name].unit or ""
                      for name in estimator.outputs})
    return {column: units.get(column, "") for column in columns}


def run_cosimulation(plant_fmu: Path, estimator_fmu: Path, manoeuvre: Manoeuvre, observers: dict[str, dict],
                     step: float = 0.01, sensors: SensorProfile = SensorProfile.REALISTIC, sensor_seed: int = 1,
                     road_seed: int = 1, log: FmuLog | None = None,
                     plant_mode: PlantMode = PlantMode.DYNAMICS, input_offsets: dict[str, float] | None = None,
                     plant_parameters: dict | None = None, instances: FmuInstances | None = None,
                     input_scales: dict[str, float] | None = None) -> pd.DataFrame:
    """Run one manoeuvre; `observers` maps a label to estimator parameter values, which come on
    top of the truck's vehicle parameters (its vehicle set, laden).

    The estimators keep the set's parameters unless their values say otherwise, also when
    `plant_parameters` changes the plant's payload (`payload_share`, `payload_shift`).

    `plant_mode` PRESCRIBED_FORCES runs the paper's set-up (the manoeuvre then only gives the
    truck and the duration). `input_scales` (estimator input name: factor) and `input_offsets`
    (name: offset in its unit) change what every estimator receives (scale x measured + offset);
    `plant_parameters` (name: value) comes on top of the plant's start values. `instances`: where the FMU instances come from and go back to (default: each made
    for this run and closed at its end).

    Returns a DataFrame: `time` [s], the plant outputs (measured estimator inputs, `*_true`
    forces, states), the commands, and per observer `<label>.<output>` for every estimator
    output. `attrs["units"]` holds the SI unit of every column and `attrs["wall_time_s"]` the
    run time.
    """
    log = log if log is not None else FmuLog()
    n_steps = int(round(manoeuvre.duration / step))
    make, release = (instances.open, instances.release) if instances is not None else (FmuInstance, FmuInstance.close)
    opened = [make(plant_fmu, "plant", log)]  # every instance made, released whatever happens
    plant = opened[0]
    estimators: list[_Estimator] = []
    started = clock.perf_counter()
    try:
        _start_plant(plant, manoeuvre, sensors, sensor_seed, road_seed, plant_mode, plant_parameters or {})
        plant_outputs, commands = plant.names("output"), plant.names("input")
        read_plant, write_commands = plant.reader(plant_outputs), plant.writer(commands)
        truck = load_truck(manoeuvre.vehicle)
        vehicle_values = dataclasses.asdict(truck.vehicle)
        for label, start_values in observers.items():
            opened.append(make(estimator_fmu, f"estimator-{label}", log))
            estimators.append(_start_estimator(opened[-1], label, {**vehicle_values, **start_values},
                                               plant_outputs, manoeuvre.duration, input_scales or {},
                                               input_offsets or {}))
        payload = plant_parameters or {}
        driver = SpeedDriver(with_payload(truck, payload.get("payload_share", 1.0), payload.get("payload_shift", 0.0)))
        speed = plant_outputs.index("speed")
        rows = []
        for k in range(n_steps + 1):
            t = k * step
            measured = read_plant()
            command = driver.commands(manoeuvre, t, measured[speed], step)
            write_commands([command[name] for name in commands])
            row = [t, *measured, *(command[name] for name in commands)]
            for estimator in estimators:
                estimator.write_inputs([scale * measured[i] + offset for i, scale, offset in
                                        zip(estimator.input_positions, estimator.scales, estimator.offsets)])
                row += estimator.read_outputs()
            rows.append(row)
            if k < n_steps:
                for fmu in [plant] + [e.fmu for e in estimators]:
                    fmu.do_step(t, step)
    finally:
        for fmu in opened:
            release(fmu)
    columns = ["time", *plant_outputs, *commands]
    for estimator in estimators:
        columns += [f"{estimator.label}.{name}" for name in estimator.outputs]
    frame = pd.DataFrame(rows, columns=columns)
    frame.attrs["units"] = _units(plant, estimators, columns)
    frame.attrs["wall_time_s"] = clock.perf_counter() - started
    return frame


def static_axle_loads(vehicle: str, plant_parameters: dict | None = None) -> tuple[float, float]:
    """Front and rear static axle load [N] of the plant's truck `vehicle` with the payload that
    `plant_parameters` gives it (`payload_share`, `payload_shift`; the set's by default), for the
    error measures by axle load (`metrics`)."""
    payload = plant_parameters or {}
    truck = with_payload(load_truck(vehicle), payload.get("payload_share", 1.0), payload.get("payload_shift", 0.0))
    weight, front_share = truck.vehicle.m * GRAVITY, truck.vehicle.front_axle_share
    return weight * front_share, weight * (1.0 - front_share)


def estimates_of(frame: pd.DataFrame, label: str) -> pd.DataFrame:
    """The columns of one observer, without its prefix, with `time`."""
    prefix = f"{label}."
    out = frame[[c for c in frame.columns if c.startswith(prefix)]].rename(columns=lambda c: c[len(prefix):])
    out.insert(0, "time", frame["time"].to_numpy())
    return out
