"""The validation report: every scenario, truck and observer, error tables and plots.

`python -m harness report` runs each manoeuvre of `scenarios/` (except the paper's, which
`python -m harness paper` covers) with each truck through the two real FMUs, all observer
configurations of `observers.toml` on one plant run, and writes into the output folder:

- `<scenario>/<vehicle>/results.csv` (time series) and `units.csv` (unit of every column);
- `<scenario>/<vehicle>/errors.csv` and `.md`: per observer and force, maximum absolute error,
  RMS error and RMS normalised by the peak force, after the settling time;
- `<scenario>/<vehicle>/<observer>.png`: estimate against true, a zoom, the error;
- `summary.csv` / `summary.md`: the normalised RMS errors of all runs [%], and the verdict of
  each floor: a configuration of `observers.toml` with `floors` is held to them on the road
  truck in steady-state circular driving, step steer and double lane change, with the realistic
  sensors at 10 ms; the others are shown for comparison.

Progress is printed one line per run; the verdict is printed last.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from truck_contract.codes import SensorProfile
from truck_contract.signals import FORCE_NAMES
from truck_plant.parameters import available_trucks

from .cosim import estimates_of, run_cosimulation
from .metrics import error_table
from .plots import plot_forces
from .scenario import available_scenarios, load_manoeuvre

IN_PLANE, VERTICAL = ("F_x_f", "F_x_r", "F_y_f", "F_y_r"), ("F_z_fl", "F_z_fr", "F_z_rl", "F_z_rr")
FLOOR_SCENARIOS = ("steady_state_circular", "step_steer", "double_lane_change")
FLOOR_VEHICLE, FLOOR_SENSORS, FLOOR_STEP = "road_truck_18t", SensorProfile.REALISTIC, 0.01  # s


@dataclass(frozen=True)
class Verdict:
    """One floor on one run: whether it was checked and holds, and what was measured against what."""

    passed: bool
    text: str
    checked: bool = True

    def line(self) -> str:
        return f"{'NOT CHECKED' if not self.checked else 'PASS' if self.passed else 'FAIL'}: {self.text}"


def run_one(plant_fmu: Path, estimator_fmu: Path, scenario: str, vehicle: str, observers: dict, step: float,
            sensors: SensorProfile, output_dir: Path, plots: bool = True) -> pd.DataFrame:
    """One manoeuvre and truck; writes `output_dir` and returns its error table (long format)."""
    manoeuvre = load_manoeuvre(scenario, vehicle)
    frame = run_cosimulation(plant_fmu, estimator_fmu, manoeuvre,
                             {name: o["parameters"] for name, o in observers.items()}, step, sensors)
    folder = output_dir
    folder.mkdir(parents=True, exist_ok=True)
    frame.to_csv(folder / "results.csv", index=False)
    pd.Series(frame.attrs["units"], name="unit").rename_axis("column").to_csv(folder / "units.csv")
    truth = frame[["time"] + [f"{n}_true" for n in FORCE_NAMES]]
    tables = []
    for name, observer in observers.items():
        estimate = estimates_of(frame, name)
        table = error_table(estimate, truth, FORCE_NAMES, t_from=manoeuvre.settle_time)
        table.insert(0, "force", table.index)
        table.insert(0, "observer", name)
        tables.append(table.reset_index(drop=True))
        if plots:
            plot_forces(truth, estimate, f"{manoeuvre.description}\n{vehicle}, {observer['label']}, "
                        f"{sensors.name.lower()} sensors, {step * 1e3:g} ms", folder / f"{name}.png",
                        zoom=_zoom(manoeuvre), error_from=manoeuvre.settle_time)
    errors = pd.concat(tables, ignore_index=True)
    errors.insert(0, "sensors", sensors.name.lower())
    errors.insert(0, "step_s", step)
    errors.insert(0, "vehicle", vehicle)
    errors.insert(0, "scenario", scenario)
    errors.to_csv(folder / "errors.csv", index=False)
    (folder / "errors.md").write_text(_errors_markdown(manoeuvre, errors, observers))
    return errors


def run_single(plant_fmu: Path, estimator_fmu: Path, scenario: str, vehicles: list[str], observers: dict,
               step: float, sensors: SensorProfile, output_dir: Path) -> int:
    """`python -m harness run`: one manoeuvre per truck into `output_dir/<scenario>/<vehicle>`."""
    for vehicle in vehicles:
        folder = output_dir / scenario / vehicle
        errors = run_one(plant_fmu, estimator_fmu, scenario, vehicle, observers, step, sensors, folder)
        table = errors.assign(rms_percent=100.0 * errors["rms_normalised"])[
            ["observer", "force", "max_abs_error_N", "rms_error_N", "rms_percent"]]
        table.columns = ["observer", "force", "max abs error [N]", "RMS error [N]", "RMS / peak [%]"]
        print(f"\n{scenario}, {vehicle}, {sensors.name.lower()} sensors, {step * 1e3:g} ms: errors after "
              f"{load_manoeuvre(scenario, vehicle).settle_time:g} s\n")
        print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
        print(f"\nwritten: {folder}")
    return 0


def _zoom(manoeuvre) -> tuple[float, float]:
    start = manoeuvre.steering.get("start", 1.0) if manoeuvre.steering.get("kind", "none") != "none" else 2.0
    return (start, min(start + 2.0, manoeuvre.duration))


def _errors_markdown(manoeuvre, errors: pd.DataFrame, observers: dict) -> str:
    lines = [f"# {manoeuvre.name}, {manoeuvre.vehicle}", "", manoeuvre.description, "",
             f"Errors after t = {manoeuvre.settle_time} s.", ""]
    for name, group in errors.groupby("observer", sort=False):
        lines += [f"## {observers[name]['label']}", "", "| force | max abs [N] | RMS [N] | RMS / peak [%] |",
                  "| --- | --- | --- | --- |"]
        lines += [f"| {r.force} | {r.max_abs_error_N:.4g} | {r.rms_error_N:.4g} | {100 * r.rms_normalised:.3g} |"
                  for r in group.itertuples()]
        lines.append("")
    return "\n".join(lines)


def summarise(errors: pd.DataFrame, observers: dict) -> tuple[pd.DataFrame, list[Verdict]]:
    """Normalised RMS [%] per run and force; the floors of each configuration that has them."""
    summary = errors.pivot_table(index=["scenario", "vehicle", "sensors", "observer"], columns="force",
                                 values="rms_normalised", sort=False)[list(FORCE_NAMES)] * 100.0
    verdicts = []
    for name, observer in observers.items():
        floors = observer.get("floors")
        if not floors:
            continue
        for scenario in FLOOR_SCENARIOS:
            key = (scenario, FLOOR_VEHICLE, FLOOR_SENSORS.name.lower(), name)
            if key not in summary.index or not (errors["step_s"] == FLOOR_STEP).all():
                verdicts.append(Verdict(False, f"{name}, {scenario}: this run does not include it (the floors are "
                                               f"for {FLOOR_VEHICLE}, {FLOOR_SENSORS.name.lower()} sensors, "
                                               f"{FLOOR_STEP * 1e3:g} ms)", checked=False))
                continue
            row = summary.loc[key]
            worst_plane, worst_vertical = row[list(IN_PLANE)].max(), row[list(VERTICAL)].max()
            verdicts.append(Verdict(
                worst_plane <= floors["in_plane_percent"] and worst_vertical <= floors["vertical_percent"],
                f"{name}, {scenario}, {FLOOR_VEHICLE}: in-plane worst {worst_plane:.2f} % "
                f"(floor {floors['in_plane_percent']:g} %), vertical worst {worst_vertical:.2f} % "
                f"(floor {floors['vertical_percent']:g} %)"))
    return summary, verdicts


def verdict_text(verdicts: list[Verdict]) -> str:
    """The floor lines and a one-line conclusion."""
    if not verdicts:
        return "No floor checked: none of the observer configurations run has floors."
    failed = sum(v.checked and not v.passed for v in verdicts)
    unchecked = sum(not v.checked for v in verdicts)
    if failed:
        conclusion = f"FAIL: {failed} of {len(verdicts)} floors missed"
    elif unchecked:
        conclusion = f"NOT CHECKED: {unchecked} of {len(verdicts)} floors not in this run"
    else:
        conclusion = f"PASS: all {len(verdicts)} floors met"
    return "\n".join([v.line() for v in verdicts] + ["", conclusion])


def main(plant_fmu: Path, estimator_fmu: Path, output_dir: Path, step: float, sensors: SensorProfile,
         observers: dict, scenarios=None, vehicles=None, plots: bool = True, check: bool = False) -> int:
    """Run the report; returns the exit status (with `check`, 1 if a floor is missed)."""
    scenarios = scenarios or available_scenarios()
    vehicles = vehicles or available_trucks()
    runs = [(s, v) for s in scenarios for v in vehicles]
    all_errors, started = [], time.perf_counter()
    for k, (scenario, vehicle) in enumerate(runs, 1):
        t0 = time.perf_counter()
        all_errors.append(run_one(plant_fmu, estimator_fmu, scenario, vehicle, observers, step, sensors,
                                  output_dir / scenario / vehicle, plots))
        print(f"[{k}/{len(runs)}] {scenario} / {vehicle}: {time.perf_counter() - t0:.1f} s", flush=True)
    errors = pd.concat(all_errors, ignore_index=True)
    summary, verdicts = summarise(errors, observers)
    output_dir.mkdir(parents=True, exist_ok=True)
    errors.to_csv(output_dir / "errors.csv", index=False)
    summary.to_csv(output_dir / "summary.csv")
    title = (f"RMS error / peak of the true force [%], after each scenario's settling time; "
             f"{sensors.name.lower()} sensors, communication step {step * 1e3:g} ms")
    text = ["# Validation summary", "", title + ".", "", _markdown_table(summary.round(2)), "",
            "## Floors", "", "Configurations with floors in harness/observers.toml, road truck, realistic "
            "sensors, 10 ms.", "", verdict_text(verdicts)]
    (output_dir / "summary.md").write_text("\n".join(text) + "\n")
    print(f"\n{title}:\n")
    with pd.option_context("display.width", 220, "display.max_columns", 20):
        print(summary.round(2).to_string())
    print("\n" + verdict_text(verdicts))
    print(f"\nReport in {output_dir} ({time.perf_counter() - started:.0f} s)")
    complete = bool(verdicts) and all(v.checked and v.passed for v in verdicts)
    return 1 if check and not complete else 0


def _markdown_table(frame: pd.DataFrame) -> str:
    index_names = list(frame.index.names)
    lines = ["| " + " | ".join(index_names + [f"{c} [%]" for c in frame.columns]) + " |",
             "| " + " | ".join(["---"] * (len(index_names) + len(frame.columns))) + " |"]
    for key, row in frame.iterrows():
        key = key if isinstance(key, tuple) else (key,)
        lines.append("| " + " | ".join([str(k) for k in key] + [f"{v:g}" for v in row]) + " |")
    return "\n".join(lines)
