"""Committed reference results: inputs and outputs of fixed scenarios, the project's numeric baseline.

`tests/reference_results/<Model>/<case>.toml` says what a case is (description, times,
start values of the FMU's parameters); `<case>_in.csv` holds its inputs and `<case>_ref.csv`
its outputs, computed once by the pure-Python cores and committed. The tests run the real FMUs
(and the cores) on `_in.csv` and compare with `_ref.csv`, so any change of the numbers fails
until it is a deliberate, reviewed update of these files:

    python -m fmu_build.reference_results            # compare the cores with the committed files
    python -m fmu_build.reference_results --update   # rewrite them (then review the diff)

Cases: `TruckPlant/cross_check` (the cross-check manoeuvre, default parameters: commands in,
every output after each step) and `TruckPlant/realistic_road_C` (the same with realistic
sensors on an ISO 8608 class C road); `ContactForceEstimator/cross_check` and
`ContactForceEstimator/realistic_road_C` (those runs' measured signals in, the eight forces out;
default parameters, the FMU's set-up for CAN signals) and
`ContactForceEstimator/paper_scenario` (the paper's scenario at 10 ms for 5 s, mining truck,
observer preset `paper`).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from . import ROOT
from .recipes import PLANT  # (also puts fmu_src on sys.path)

from truck_contact_forces.estimator import ContactForceEstimator  # noqa: E402
from truck_contact_forces.interface import estimator_variables, parameters_from_fmu_values  # noqa: E402
from truck_contact_forces.settings import observer_preset  # noqa: E402
from truck_contract.signals import FORCE_NAMES, INPUT_NAMES  # noqa: E402
from truck_contract.vehicle import load_vehicle_parameters  # noqa: E402
from truck_plant.interface import COMMAND_NAMES  # noqa: E402
from truck_plant.plant import ReferencePlant  # noqa: E402
from truck_plant.prescribed_forces import PaperScenario, generate  # noqa: E402
from truck_plant.settings import PlantSettings  # noqa: E402

REFERENCE_DIR = ROOT / "tests" / "reference_results"
RELATIVE_TOLERANCE = 1e-9
"""Largest difference to a reference column allowed, relative to the column's peak magnitude."""
PLANT_REFERENCE_OUTPUTS = tuple(v.name for v in PLANT.variables if v.causality == "output")
REALISTIC_ROAD = {"sensor_profile": 2, "sensor_seed": 1, "road_class": 3, "road_seed": 1}  # ISO 8608 class C


@dataclass(frozen=True)
class ReferenceCase:
    """One committed case of one FMU."""

    model: str
    name: str

    @property
    def folder(self) -> Path:
        return REFERENCE_DIR / self.model

    @property
    def settings(self) -> dict:
        with (self.folder / f"{self.name}.toml").open("rb") as stream:
            return tomllib.load(stream)

    @property
    def start_values(self) -> dict:
        return self.settings.get("start_values", {})

    def inputs(self) -> pd.DataFrame:
        return pd.read_csv(self.folder / f"{self.name}_in.csv")

    def reference(self) -> pd.DataFrame:
        return pd.read_csv(self.folder / f"{self.name}_ref.csv")


CASES = (ReferenceCase("TruckPlant", "cross_check"), ReferenceCase("TruckPlant", "realistic_road_C"),
         ReferenceCase("ContactForceEstimator", "cross_check"), ReferenceCase("ContactForceEstimator", "realistic_road_C"),
         ReferenceCase("ContactForceEstimator", "paper_scenario"))


def differences(reference: pd.DataFrame, result: pd.DataFrame) -> dict[str, float]:
    """Largest |result - reference| of each reference column over its peak magnitude [-]."""
    out = {}
    for column in reference.columns:
        expected, actual = reference[column].to_numpy(float), np.asarray(result[column], dtype=float)
        peak = max(float(np.max(np.abs(expected))), 1e-300)
        out[column] = float(np.max(np.abs(actual - expected))) / peak
    return out


# -- the cores on each case -------------------------------------------------------------------

def cross_check_commands(t: float) -> dict[str, float]:
    """The cross-check manoeuvre: drive torque and steering ramped in from zero, then held."""
    ramp = lambda t0, t1: min(max((t - t0) / (t1 - t0), 0.0), 1.0)
    return {"steering_cmd": 0.03 * ramp(1.0, 2.0), "T_drive_f": 0.0, "T_drive_r": 2500.0 * ramp(0.0, 0.5),
            "T_brake_f": 0.0, "T_brake_r": 0.0}


def plant_core(commands: pd.DataFrame, start_values: dict, step_size: float,
               outputs_kept=PLANT_REFERENCE_OUTPUTS) -> pd.DataFrame:
    """`ReferencePlant` on the commands of `_in.csv`: the outputs after each step (at each row's time)."""
    plant = ReferencePlant(PlantSettings(**start_values))
    rows = commands.to_dict("records")
    outputs = [plant.outputs(rows[0])]
    for row in rows[:-1]:
        plant.step(row["time"], step_size, row)
        outputs.append(plant.outputs(row))
    return pd.DataFrame({"time": commands["time"], **{n: [o[n] for o in outputs] for n in outputs_kept}})


def estimator_core(signals: pd.DataFrame, start_values: dict) -> pd.DataFrame:
    """The core estimator on the signals of `_in.csv`, parameters as the FMU would read them."""
    values = {v.name: v.start for v in estimator_variables() if v.causality == "parameter"}
    values.update(start_values)
    estimates = ContactForceEstimator(*parameters_from_fmu_values(values)).run(
        signals["time"].to_numpy(), signals[list(INPUT_NAMES)].to_numpy())
    return pd.DataFrame({"time": signals["time"], **{name: estimates[name] for name in FORCE_NAMES}})


def run_core(case: ReferenceCase) -> pd.DataFrame:
    """What the cores compute today on the case's committed inputs."""
    if case.model == "TruckPlant":
        return plant_core(case.inputs(), case.start_values, case.settings["step_size"])
    return estimator_core(case.inputs(), case.start_values)


# -- writing the cases --------------------------------------------------------------------------

def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    return repr(value)


def _write(case: ReferenceCase, description: str, times: np.ndarray, inputs: pd.DataFrame,
           reference: pd.DataFrame, start_values: dict) -> None:
    case.folder.mkdir(parents=True, exist_ok=True)
    step = float(times[1] - times[0])
    lines = [f'description = "{description}"', f"start_time = {float(times[0])!r}",
             f"stop_time = {float(times[-1])!r}", f"step_size = {step!r}", "", "[start_values]"]
    lines += [f"{name} = {_toml_value(value)}" for name, value in start_values.items()]
    (case.folder / f"{case.name}.toml").write_text("\n".join(lines) + "\n")
    inputs.to_csv(case.folder / f"{case.name}_in.csv", index=False, float_format="%.17g")
    reference.to_csv(case.folder / f"{case.name}_ref.csv", index=False, float_format="%.17g")


def write_all() -> None:
    """Recompute every case with the cores and overwrite the committed files."""
    step, stop = 0.01, 6.0
    times = step * np.arange(int(round(stop / step)) + 1)
    commands = pd.DataFrame([{"time": t, **cross_check_commands(float(t))} for t in times])
    commands = commands[["time", *COMMAND_NAMES]]
    manoeuvre = "Drive torque ramped to 2500 N.m over 0.5 s, steering ramped to 0.03 rad between 1 and 2 s"
    _write(CASES[0], f"{manoeuvre}; default parameters (road truck, ideal sensors, flat road); outputs after each "
           "step", times, commands, plant_core(commands, {}, step), {})
    _write(CASES[1], f"{manoeuvre}; realistic sensors (seed 1) on an ISO 8608 class C road (seed 1); outputs after "
           "each step", times, commands, plant_core(commands, REALISTIC_ROAD, step), REALISTIC_ROAD)
    signals = plant_core(commands, {}, step, INPUT_NAMES)
    _write(CASES[2], "The measured signals of the TruckPlant cross_check run; default parameters; "
           "each row's forces are the estimate for that row's inputs", times, signals,
           estimator_core(signals, {}), {})
    realistic = plant_core(commands, REALISTIC_ROAD, step, INPUT_NAMES)
    _write(CASES[3], "The measured signals of the TruckPlant realistic_road_C run; default parameters (the FMU's "
           "set-up for CAN signals)", times, realistic, estimator_core(realistic, {}), {})
    scenario = PaperScenario(duration=5.0)
    paper = generate(scenario, step)
    start_values = {v.name: v.start for v in estimator_variables(load_vehicle_parameters(scenario.vehicle))
                    if v.causality == "parameter" and v.name in dataclasses.asdict(
                        load_vehicle_parameters(scenario.vehicle))}
    start_values.update(observer_preset("paper")["parameters"])
    paper_in = paper[["time", *INPUT_NAMES]]
    _write(CASES[4], "The paper's constant-steer scenario (docs/method.md section 7.1), 5 s at 10 ms, mining truck, "
           "observer preset paper", paper["time"].to_numpy(), paper_in, estimator_core(paper_in, start_values),
           start_values)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m fmu_build.reference_results",
                                     description="Compare the cores with the committed reference results, or "
                                                 "rewrite them.")
    parser.add_argument("--update", action="store_true", help="recompute and overwrite the committed files")
    args = parser.parse_args(argv)
    if args.update:
        write_all()
        print(f"rewrote the reference results in {REFERENCE_DIR}; review `git diff --stat` before committing")
        return 0
    worst = 0.0
    for case in CASES:
        diffs = differences(case.reference(), run_core(case))
        column = max(diffs, key=diffs.get)
        worst = max(worst, diffs[column])
        shown = "none (identical)" if diffs[column] == 0.0 else f"{diffs[column]:.3g} of peak ({column})"
        print(f"{case.model}/{case.name}: largest difference {shown}")
    verdict = "within" if worst <= RELATIVE_TOLERANCE else "OUTSIDE"
    print(f"{verdict} the tolerance {RELATIVE_TOLERANCE:g}")
    return 0 if worst <= RELATIVE_TOLERANCE else 1


if __name__ == "__main__":
    sys.exit(main())
