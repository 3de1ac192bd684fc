"""The Modelica Association's fmi-cross-check layout for both FMUs (an exporting tool's share).

For each FMU, `write_cross_check(root, ...)` writes
`<root>/fmus/2.0/cs/linux64/truck-contact-forces/<version>/<Model>/` with `<Model>.fmu`,
`<Model>_in.csv` (inputs), `<Model>_ref.csv` (reference outputs), `<Model>_ref.opt` (start,
stop, step, tolerance) and `ReadMe.md`. Both FMUs run with their default parameters (the
road truck), as an importing tool of the cross-check runs them.

The references are computed by the pure-Python cores, not by the FMUs, so re-simulating the
FMU against them checks the FMU:

- TruckPlant: the driver's commands (a steering ramp with a drive torque) are `_in.csv`;
  `_ref.csv` holds selected outputs of `truck_plant.ReferencePlant` after each step;
- ContactForceEstimator: `_in.csv` holds the plant's measured signals of that run; `_ref.csv`
  the core estimator's forces at each sample time (outputs for the inputs of the same time:
  the FMU has direct feedthrough).
"""

from __future__ import annotations

import importlib.metadata
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from truck_contact_forces import __version__
from truck_contact_forces.estimator import ContactForceEstimator
from truck_contact_forces.interface import DEFAULT_VEHICLE
from truck_contact_forces.parameters import ObserverSettings, load_vehicle_parameters
from truck_contact_forces.signals import FORCE_NAMES, INPUT_NAMES
from truck_plant.interface import COMMANDS
from truck_plant.plant import ReferencePlant

TOOL, PLATFORM = "truck-contact-forces", "linux64"
START_TIME, STOP_TIME, STEP_SIZE, REL_TOL = 0.0, 6.0, 0.01, 1e-4  # s, s, s, -
PLANT_REFERENCE_OUTPUTS = ("speed", "yaw_rate", "a_y", "roll_angle", "F_y_f_true", "F_y_r_true",
                           "F_z_fl_true", "F_z_fr_true")


def commands_at(t: float) -> dict[str, float]:
    """The cross-check manoeuvre: drive torque and steering ramped in from zero, then held."""
    ramp = lambda t0, t1: min(max((t - t0) / (t1 - t0), 0.0), 1.0)
    return {"steering_cmd": 0.03 * ramp(1.0, 2.0), "T_drive_f": 0.0, "T_drive_r": 2500.0 * ramp(0.0, 0.5),
            "T_brake_f": 0.0, "T_brake_r": 0.0}


def reference_runs() -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """(plant inputs, plant reference, estimator inputs, estimator reference) from the cores."""
    n = int(round((STOP_TIME - START_TIME) / STEP_SIZE))
    times = START_TIME + STEP_SIZE * np.arange(n + 1)
    plant = ReferencePlant()  # the FMU's defaults
    commands = [commands_at(float(t)) for t in times]
    outputs = [plant.outputs(commands[0])]
    for k in range(n):
        plant.step(float(times[k]), STEP_SIZE, commands[k])
        outputs.append(plant.outputs(commands[k]))
    plant_in = pd.DataFrame({"time": times, **{name: [c[name] for c in commands] for name, _, _ in COMMANDS}})
    plant_ref = pd.DataFrame({"time": times, **{name: [o[name] for o in outputs] for name in PLANT_REFERENCE_OUTPUTS}})
    estimator_in = pd.DataFrame({"time": times, **{name: [o[name] for o in outputs] for name in INPUT_NAMES}})
    core = ContactForceEstimator(load_vehicle_parameters(DEFAULT_VEHICLE), ObserverSettings())
    estimates = core.run(times, estimator_in[list(INPUT_NAMES)].to_numpy())
    estimator_ref = pd.DataFrame({"time": times, **{name: estimates[name] for name in FORCE_NAMES}})
    return plant_in, plant_ref, estimator_in, estimator_ref


README = """# {model} {version} (truck-contact-forces)

{summary}

- Exported by the truck-contact-forces build (`build_fmu.py`, pythonfmu {pythonfmu} with the
  project's native guard), FMI 2.0 Co-Simulation, linux64.
- The FMU runs Python inside the importing tool: see `documentation/externalDependencies.txt`
  in the FMU (CPython {python} as a shared library, numpy; the plant also pandas).
- Default parameters. `{model}_in.csv`: {inputs}. `{model}_ref.csv`: {reference}, computed
  by the project's pure-Python core (not by the FMU).
- {timing}
"""


def _write_model(folder: Path, fmu: Path, inputs: pd.DataFrame, reference: pd.DataFrame, text: dict) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    model = folder.name
    shutil.copy2(fmu, folder / f"{model}.fmu")
    inputs.to_csv(folder / f"{model}_in.csv", index=False, float_format="%.17g")
    reference.to_csv(folder / f"{model}_ref.csv", index=False, float_format="%.17g")
    (folder / f"{model}_ref.opt").write_text(
        f"StartTime, {START_TIME!r}\nStopTime, {STOP_TIME!r}\nStepSize, {STEP_SIZE!r}\nRelTol, {REL_TOL!r}\n")
    (folder / "ReadMe.md").write_text(README.format(
        model=model, version=__version__, pythonfmu=importlib.metadata.version("pythonfmu"),
        python=f"{sys.version_info.major}.{sys.version_info.minor}", **text))
    return folder


def write_cross_check(root: Path, estimator_fmu: Path, plant_fmu: Path) -> list[Path]:
    """Write both model folders under `root` (e.g. dist/cross-check); return them."""
    base = Path(root) / "fmus" / "2.0" / "cs" / PLATFORM / TOOL / __version__
    plant_in, plant_ref, estimator_in, estimator_ref = reference_runs()
    if not all(np.isfinite(frame.to_numpy()).all() for frame in (plant_ref, estimator_ref)):
        raise RuntimeError("cross-check reference is not finite")
    plant = _write_model(base / "TruckPlant", plant_fmu, plant_in, plant_ref, {
        "summary": "Reference two-axle truck (road truck 18 t) with Magic Formula tyres, for validating "
                   "the contact-force estimator.",
        "inputs": "the driver's commands, a drive torque ramped in over 0.5 s and a steering ramp to "
                  "0.03 rad between 1 and 2 s",
        "reference": ", ".join(PLANT_REFERENCE_OUTPUTS),
        "timing": "Outputs after fmi2DoStep(t, h) are those at t + h (no direct feedthrough)."})
    estimator = _write_model(base / "ContactForceEstimator", estimator_fmu, estimator_in, estimator_ref, {
        "summary": "Virtual sensor of the eight tyre contact forces of a two-axle truck.",
        "inputs": "the 16 measured signals of the TruckPlant run of this folder's sibling",
        "reference": "the eight forces, each row the estimate for that row's inputs",
        "timing": "Direct feedthrough: the outputs read after setting the inputs of time t are the "
                  "estimate for t. A master that records after fmi2DoStep(t, h), before setting the "
                  "inputs of t + h, records at t + h the estimate for t (one step late); with the "
                  f"{STEP_SIZE:g} s step the reference band of the cross-check rules covers it."})
    return [plant, estimator]

