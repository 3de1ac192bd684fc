"""The paper's scenario through the estimator FMU (docs/method.md section 7.1): errors, plots, floors.

For every observer configuration of `scenarios/paper_constant_steer.toml` and every
communication step, the closed-form signals of `truck_plant.prescribed_forces` are fed to the real
`ContactForceEstimator.fmu` through FMPy (`fmu_runner`), and the errors against the injected
forces are measured after the settling time. Writes `errors.csv`, `errors.md`, a PNG per
configuration, force group and the first and last step, and `summary.png` into the output
folder, prints the table and checks the floors that the scenario file gives its configurations
(`floors`: the super-twisting configuration with the paper's gains against the paper's figure
13; `chattering_floor_N`: the raw first-order observer must chatter as in its figures 6-9).
Returns False if a floor is missed.
"""

from __future__ import annotations

import dataclasses
import time
import tomllib
from pathlib import Path

import pandas as pd
from fmpy.ssp.ssd import read_ssd

from truck_contract.codes import PlantMode, SensorProfile
from truck_contract.signals import FORCE_NAMES
from truck_contract.vehicle import load_vehicle_parameters
from truck_plant.prescribed_forces import PaperScenario, generate

from truck_contact_forces.settings import PAPER_PRESET

from .configurations import resolve
from .fmu_runner import run_estimator_fmu
from .metrics import error_table
from .plots import plot_comparison, plot_forces

SCENARIO_FILE = Path(__file__).with_name("scenarios") / "paper_constant_steer.toml"
LONGITUDINAL, LATERAL = ("F_x_f", "F_x_r"), ("F_y_f", "F_y_r")
SUMMARY_FIGURE = {"first_order_raw": "first order, raw (paper fig. 7)",
                  "super_twisting": "super-twisting, implicit (default)"}


def load_configuration(path: Path = SCENARIO_FILE) -> dict:
    """The paper scenario's file, observer presets resolved, with the scenario's truck as `vehicle`."""
    with path.open("rb") as stream:
        config = tomllib.load(stream)
    config["observers"] = resolve(config["observers"])
    config["vehicle"] = PaperScenario().vehicle
    return config


def floor_configurations(config: dict) -> list[str]:
    """The configurations that carry a floor (an accuracy or a chattering floor)."""
    return [name for name, o in config["observers"].items() if "floors" in o or "chattering_floor_N" in o]


def run(fmu_path: Path, output_dir: Path, steps: list[float] | None = None,
        observers: list[str] | None = None, plots: bool = True,
        plant_fmu: Path | None = None) -> tuple[pd.DataFrame, bool]:
    """Run the validation; return the long error table and whether every floor is met.

    With `plant_fmu`, the configurations that carry floors also run through the two FMUs
    (the plant in its prescribed_forces mode), at the first communication step.
    """
    config = load_configuration()
    vehicle = load_vehicle_parameters(config["vehicle"])
    vehicle_values = dataclasses.asdict(vehicle)
    scenario = PaperScenario()
    steps = steps or config["communication_steps"]
    names = observers or list(config["observers"])
    settle, window = config["settle_time"], config["paper_window"]
    rows, verdicts, summary = [], [], {}
    output_dir.mkdir(parents=True, exist_ok=True)
    for step in steps:
        signals = generate(scenario, step, vehicle)
        for name in names:
            observer = config["observers"][name]
            started = time.perf_counter()
            estimate = run_estimator_fmu(fmu_path, signals, {**vehicle_values, **observer["parameters"]})
            elapsed = time.perf_counter() - started
            table = error_table(estimate, signals, FORCE_NAMES, t_from=settle)
            paper = error_table(estimate, signals, FORCE_NAMES, t_from=window[0], t_to=window[1])
            table["max_abs_error_paper_window_N"] = paper["max_abs_error_N"]
            table.insert(0, "force", table.index)
            table.insert(0, "step_s", step)
            table.insert(0, "observer", name)
            rows.append(table.reset_index(drop=True))
            print(f"  {name:24s} h = {step * 1e3:4.0f} ms  ({len(signals)} steps in {elapsed:.1f} s)",
                  flush=True)
            verdicts += check_floors(name, observer, step, table)
            if plots and step in (steps[0], steps[-1]):
                plot_forces(signals, estimate, f"{observer['label']}, communication step {step * 1e3:g} ms",
                            output_dir / f"{name}_{step * 1e3:g}ms.png", true_label="true (injected)")
            if step == steps[0] and name in SUMMARY_FIGURE:
                summary[SUMMARY_FIGURE[name]] = estimate
        if plots and step == steps[0] and len(summary) == len(SUMMARY_FIGURE):
            plot_comparison(signals, summary, ("F_x_r", "F_y_f", "F_z_rr"), output_dir / "summary.png",
                            title=f"Paper scenario, {config['vehicle']}, {step * 1e3:g} ms: estimate and "
                                  "injected force, 7-8 s", true_label="true (injected)")
    if plant_fmu is not None:
        rows += through_plant(plant_fmu, fmu_path, config, steps[0], verdicts)
    errors = pd.concat(rows, ignore_index=True)
    errors.to_csv(output_dir / "errors.csv", index=False)
    (output_dir / "errors.md").write_text(markdown_report(config, errors, verdicts))
    return errors, all(ok for ok, _ in verdicts)


def through_plant(plant_fmu: Path, fmu_path: Path, config: dict, step: float, verdicts: list) -> list[pd.DataFrame]:
    """The floor configurations co-simulated with TruckPlant.fmu in prescribed_forces mode."""
    from .cosim import estimates_of, run_cosimulation
    from .scenario import paper_manoeuvre
    names = floor_configurations(config)
    observers = {n: config["observers"][n]["parameters"] for n in names}
    started = time.perf_counter()
    frame = run_cosimulation(plant_fmu, fmu_path, paper_manoeuvre(), observers, step=step,
                             sensors=SensorProfile.IDEAL, plant_mode=PlantMode.PRESCRIBED_FORCES)
    print(f"  through TruckPlant.fmu   h = {step * 1e3:4.0f} ms  ({len(frame)} steps in "
          f"{time.perf_counter() - started:.1f} s)", flush=True)
    truth = frame[["time"] + [f"{n}_true" for n in FORCE_NAMES]]
    rows = []
    for name in names:
        table = error_table(estimates_of(frame, name), truth, FORCE_NAMES, t_from=config["settle_time"])
        window = config["paper_window"]
        paper = error_table(estimates_of(frame, name), truth, FORCE_NAMES, t_from=window[0], t_to=window[1])
        table["max_abs_error_paper_window_N"] = paper["max_abs_error_N"]
        label = f"{name}@TruckPlant"
        verdicts += check_floors(label, config["observers"][name], step, table)
        table.insert(0, "force", table.index)
        table.insert(0, "step_s", step)
        table.insert(0, "observer", label)
        rows.append(table.reset_index(drop=True))
        config["observers"][label] = {**config["observers"][name],
                                      "label": config["observers"][name]["label"] + ", through TruckPlant.fmu"}
    return rows


PAPER_PARAMETER_SET = PAPER_PRESET  # the SSP's parameter set of the paper's set-up takes the preset's name
PAPER_OBSERVER = "super_twisting"  # the configuration of the paper scenario's file that it binds


def run_native(ssp_path: Path, output_dir: Path) -> tuple[pd.DataFrame, bool]:
    """The paper's floors through dist/TruckWithEstimator.ssp in the native host ecos.

    Runs the SSP's `paper` parameter set at 1 ms over the whole scenario with `truck-fmu-host`,
    reads ecos's CSV and measures the estimator's errors against the plant's injected forces.
    """
    from . import native_host
    config = load_configuration()
    step = 0.001
    system_name = read_ssd(str(ssp_path)).name
    if native_host.simulate(ssp_path, step, PaperScenario().duration, output_dir, PAPER_PARAMETER_SET) != 0:
        return pd.DataFrame(), False
    csv = pd.read_csv(output_dir / f"{system_name}.csv", skipinitialspace=True)
    csv.columns = [c.strip() for c in csv.columns]
    estimates = {name: csv[f"estimator::{name}[REAL]"].to_numpy() for name in FORCE_NAMES}
    truth = pd.DataFrame({"time": csv["time"], **{f"{n}_true": csv[f"plant::{n}_true[REAL]"] for n in FORCE_NAMES}})
    table = error_table(estimates, truth, FORCE_NAMES, t_from=config["settle_time"])
    verdicts = check_floors(f"{PAPER_OBSERVER}@ecos", config["observers"][PAPER_OBSERVER], step, table)
    print(f"{ssp_path.name} in ecos, 1 ms, maximum absolute error [N] after {config['settle_time']} s:")
    print(table["max_abs_error_N"].to_frame().T.to_string(index=False, float_format=lambda v: f"{v:.4f}"))
    for ok, text in verdicts:
        print(f"- {'PASS' if ok else 'FAIL'}: {text}")
    table.to_csv(output_dir / "errors.csv")
    return table, all(ok for ok, _ in verdicts)


def check_floors(name: str, observer: dict, step: float, table: pd.DataFrame) -> list[tuple[bool, str]]:
    """The paper's floors of the scenario file (`floors`, `chattering_floor_N`), at its 1 kHz rate."""
    if step > 0.001 + 1e-12:
        return []
    verdicts = []
    floors = observer.get("floors")
    if floors:
        long_max = table.loc[list(LONGITUDINAL), "max_abs_error_N"].max()
        lat_max = table.loc[list(LATERAL), "max_abs_error_N"].max()
        verdicts.append((long_max < floors["longitudinal_N"],
                         f"{name}: max longitudinal error {long_max:.3f} N < {floors['longitudinal_N']} N"))
        verdicts.append((lat_max < floors["lateral_N"],
                         f"{name}: max lateral error {lat_max:.3f} N < {floors['lateral_N']} N"))
    if "chattering_floor_N" in observer:
        band = table.loc[list(LONGITUDINAL), "max_abs_error_N"].min()
        verdicts.append((band >= observer["chattering_floor_N"],
                         f"{name}: chattering visible, longitudinal error band {band:.0f} N "
                         f">= {observer['chattering_floor_N']} N"))
    return verdicts


def markdown_report(config: dict, errors: pd.DataFrame, verdicts) -> str:
    lines = [f"# {config['description']}", "",
             f"Vehicle `{config['vehicle']}`; errors from t = {config['settle_time']} s to the end; "
             f"the last column is the paper's figure-13 window {config['paper_window']} s.", ""]
    for name, group in errors.groupby("observer", sort=False):
        lines += [f"## {config['observers'][name]['label']}", "",
                  "| step [ms] | force | max abs [N] | RMS [N] | RMS / peak [%] | max abs 9.9-10 s [N] |",
                  "| --- | --- | --- | --- | --- | --- |"]
        for _, r in group.iterrows():
            lines.append(f"| {r.step_s * 1e3:g} | {r.force} | {r.max_abs_error_N:.4g} | {r.rms_error_N:.4g} | "
                         f"{100 * r.rms_normalised:.3g} | {r.max_abs_error_paper_window_N:.4g} |")
        lines.append("")
    lines += ["## Floors (1 kHz)", ""] + ([f"- {'PASS' if ok else 'FAIL'}: {text}" for ok, text in verdicts]
                                          or ["- not checked: the floors are checked at 1 ms, which this run "
                                              "does not include"])
    return "\n".join(lines) + "\n"


def print_summary(errors: pd.DataFrame) -> None:
    pivot = errors.pivot_table(index=["observer", "step_s"], columns="force", values="max_abs_error_N",
                               sort=False)[list(FORCE_NAMES)]
    with pd.option_context("display.width", 200, "display.max_columns", 20, "display.float_format",
                           lambda v: f"{v:10.3f}"):
        print("\nMaximum absolute error [N] after the settling time:")
        print(pivot)


def main(fmu_path: Path, output_dir: Path, steps=None, observers=None, plant_fmu: Path | None = None) -> int:
    print(f"Paper scenario through {fmu_path}:")
    errors, ok = run(fmu_path, output_dir, steps, observers, plant_fmu=plant_fmu)
    print_summary(errors)
    print()
    print((output_dir / "errors.md").read_text().split("## Floors (1 kHz)")[1].strip())
    print(f"\nReport: {output_dir / 'errors.md'}")
    return 0 if ok else 1

