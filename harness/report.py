"""The validation report: every scenario, truck and observer, error tables and plots.

`python -m harness report` runs each manoeuvre of `scenarios/` (except the paper's, which
`python -m harness paper` covers) with each truck through the two real FMUs, all observer
configurations of `observers.toml` on one plant run, and writes into the output folder:

- `<scenario>/<vehicle>/results.csv` (time series) and `units.csv` (unit of every column);
- `<scenario>/<vehicle>/errors.csv` and `.md`: per observer and force, maximum absolute error,
  RMS error and RMS normalised by the peak force, after the settling time;
- `<scenario>/<vehicle>/<observer>.png`: estimate against true, a zoom, the error;
- `summary.csv` / `summary.md`: the normalised RMS errors of all runs, with the floors of the
  plant issue checked for the road truck in steady-state circular driving, step steer and
  double lane change with the realistic sensors.

Progress is printed one line per run.
"""

from __future__ import annotations

import sys
import time
import tomllib
from pathlib import Path

import pandas as pd

from truck_contact_forces import FORCE_NAMES

from .cosim import estimates_of, run_cosimulation
from .metrics import error_table
from .plots import plot_forces
from .scenario import PAPER_SCENARIO, available_scenarios, load_manoeuvre

OBSERVER_FILE = Path(__file__).with_name("observers.toml")
VEHICLES = ("road_truck_18t", "mining_truck_76t")
IN_PLANE, VERTICAL = ("F_x_f", "F_x_r", "F_y_f", "F_y_r"), ("F_z_fl", "F_z_fr", "F_z_rl", "F_z_rr")
FLOOR_SCENARIOS = ("steady_state_circular", "step_steer", "double_lane_change")
FLOORS = {"in_plane": 0.05, "vertical": 0.02}  # normalised RMS, road truck, realistic sensors, 10 ms


def load_observers(path: Path = OBSERVER_FILE) -> dict[str, dict]:
    with path.open("rb") as stream:
        return tomllib.load(stream)


def run_one(plant_fmu: Path, estimator_fmu: Path, scenario: str, vehicle: str, observers: dict, step: float,
            sensors: str, output_dir: Path, plots: bool = True) -> pd.DataFrame:
    """One manoeuvre and truck; writes its folder and returns its error table (long format)."""
    manoeuvre = load_manoeuvre(scenario, vehicle)
    frame = run_cosimulation(plant_fmu, estimator_fmu, manoeuvre,
                             {name: o["parameters"] for name, o in observers.items()}, step, sensors)
    folder = output_dir / scenario / vehicle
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
            plot_forces(truth, estimate, f"{manoeuvre.description}\n{vehicle}, {observer['label']}, {sensors} "
                        f"sensors, {step * 1e3:g} ms", folder / f"{name}.png",
                        zoom=_zoom(manoeuvre), error_from=manoeuvre.settle_time)
    errors = pd.concat(tables, ignore_index=True)
    errors.insert(0, "sensors", sensors)
    errors.insert(0, "step_s", step)
    errors.insert(0, "vehicle", vehicle)
    errors.insert(0, "scenario", scenario)
    errors.to_csv(folder / "errors.csv", index=False)
    (folder / "errors.md").write_text(_errors_markdown(manoeuvre, errors, observers))
    return errors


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


def summarise(errors: pd.DataFrame, observers: dict) -> tuple[pd.DataFrame, list[tuple[bool, str]]]:
    """Normalised RMS [%] per run and force; the floors on the road truck's three manoeuvres."""
    summary = errors.pivot_table(index=["scenario", "vehicle", "sensors", "observer"], columns="force",
                                 values="rms_normalised", sort=False)[list(FORCE_NAMES)] * 100.0
    verdicts = []
    for observer in observers:
        for scenario in FLOOR_SCENARIOS:
            key = (scenario, "road_truck_18t", "realistic", observer)
            if key not in summary.index:
                continue
            row = summary.loc[key]
            worst_plane, worst_vertical = row[list(IN_PLANE)].max(), row[list(VERTICAL)].max()
            verdicts.append((worst_plane <= 100 * FLOORS["in_plane"] and worst_vertical <= 100 * FLOORS["vertical"],
                             f"{observer}, {scenario}: in-plane worst {worst_plane:.2f} % (floor 5 %), "
                             f"vertical worst {worst_vertical:.2f} % (floor 2 %)"))
    return summary, verdicts


def main(plant_fmu: Path, estimator_fmu: Path, output_dir: Path, step: float = 0.01, sensors: str = "realistic",
         scenarios=None, vehicles=None, plots: bool = True) -> int:
    observers = load_observers()
    scenarios = scenarios or [s for s in available_scenarios() if s != PAPER_SCENARIO]
    vehicles = vehicles or list(VEHICLES)
    runs = [(s, v) for s in scenarios for v in vehicles]
    all_errors, started = [], time.perf_counter()
    for k, (scenario, vehicle) in enumerate(runs, 1):
        t0 = time.perf_counter()
        all_errors.append(run_one(plant_fmu, estimator_fmu, scenario, vehicle, observers, step, sensors,
                                  output_dir, plots))
        print(f"[{k}/{len(runs)}] {scenario} / {vehicle}: {time.perf_counter() - t0:.1f} s", flush=True)
    errors = pd.concat(all_errors, ignore_index=True)
    summary, verdicts = summarise(errors, observers)
    output_dir.mkdir(parents=True, exist_ok=True)
    errors.to_csv(output_dir / "errors.csv", index=False)
    summary.to_csv(output_dir / "summary.csv")
    text = ["# Validation summary: RMS error / peak force [%]", "",
            f"Communication step {step * 1e3:g} ms, {sensors} sensors, errors after each scenario's settling time.",
            "", _markdown_table(summary.round(2)), "",
            "## Floors (road truck, realistic sensors, 10 ms)", ""]
    text += [f"- {'PASS' if ok else 'FAIL'}: {line}" for ok, line in verdicts]
    (output_dir / "summary.md").write_text("\n".join(text) + "\n")
    with pd.option_context("display.width", 220, "display.max_columns", 20):
        print(summary.round(2).to_string())
    print("\n" + "\n".join(f"{'PASS' if ok else 'FAIL'}: {line}" for ok, line in verdicts))
    print(f"\nReport in {output_dir} ({time.perf_counter() - started:.0f} s)")
    return 0


def _markdown_table(frame: pd.DataFrame) -> str:
    index_names = list(frame.index.names)
    lines = ["| " + " | ".join(index_names + list(frame.columns)) + " |",
             "| " + " | ".join(["---"] * (len(index_names) + len(frame.columns))) + " |"]
    for key, row in frame.iterrows():
        key = key if isinstance(key, tuple) else (key,)
        lines.append("| " + " | ".join([str(k) for k in key] + [f"{v:g}" for v in row]) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main(Path("dist/TruckPlant.fmu"), Path("dist/ContactForceEstimator.fmu"), Path("results/report")))
