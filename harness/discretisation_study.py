"""Why the default discretisation (docs/method.md section 4.3): errors of each scheme at 1, 5 and 10 ms.

Runs the core estimator (no FMU: the FMU gives the same numbers to round-off, see the tests)
on the paper's scenario sampled at each communication step, for each observer with

- implicit sign, with and without the half-step lead compensation;
- explicit Euler, as in the paper, with 1 and with 10 internal sub-steps.

Prints and writes the maximum absolute error after 1 s per force group (longitudinal,
lateral, vertical) and the cost per step.
"""

from __future__ import annotations

import time
from pathlib import Path

import pandas as pd

from truck_contact_forces import ContactForceEstimator, ObserverSettings
from truck_contact_forces.settings import PARAMETER_FIELDS
from truck_contract.signals import FORCE_NAMES, INPUT_NAMES
from truck_contract.vehicle import load_vehicle_parameters
from truck_plant.prescribed_forces import PaperScenario, generate

from .metrics import error_table
from .paper_validation import load_configuration

SCHEMES = {
    "implicit + lead (default)": dict(discretisation=1, lead_compensation=True),
    "implicit": dict(discretisation=1, lead_compensation=False),
    "explicit": dict(discretisation=2, n_substeps=1),
    "explicit, 10 sub-steps": dict(discretisation=2, n_substeps=10),
}
GROUPS = {"F_x max [N]": ["F_x_f", "F_x_r"], "F_y max [N]": ["F_y_f", "F_y_r"],
          "F_z max [N]": ["F_z_fl", "F_z_fr", "F_z_rl", "F_z_rr"]}


def run(steps=(0.001, 0.005, 0.01)) -> pd.DataFrame:
    config = load_configuration()
    vehicle = load_vehicle_parameters(config["vehicle"])
    observer_names = ["super_twisting", "super_twisting_observer", "first_order_implicit"]
    settings_fields = set(PARAMETER_FIELDS)
    rows = []
    for step in steps:
        signals = generate(PaperScenario(), step, vehicle)
        inputs = signals[list(INPUT_NAMES)].to_numpy()
        for name in observer_names:
            base = {k: v for k, v in config["observers"][name]["parameters"].items() if k in settings_fields}
            for scheme, options in SCHEMES.items():
                estimator = ContactForceEstimator(vehicle, ObserverSettings.from_values(**{**base, **options}))
                started = time.perf_counter()
                estimate = estimator.run(signals["time"], inputs)
                cost = (time.perf_counter() - started) / len(signals)
                table = error_table(estimate, signals, FORCE_NAMES, t_from=config["settle_time"])
                row = {"observer": name, "scheme": scheme, "step [ms]": step * 1e3}
                row.update({g: table.loc[forces, "max_abs_error_N"].max() for g, forces in GROUPS.items()})
                row["core cost [us/step]"] = cost * 1e6
                rows.append(row)
    return pd.DataFrame(rows)


def main(output_dir: Path) -> int:
    table = run()
    output_dir.mkdir(parents=True, exist_ok=True)
    table.to_csv(output_dir / "discretisation.csv", index=False)
    with pd.option_context("display.width", 200, "display.max_columns", 20,
                           "display.float_format", lambda v: f"{v:11.3f}"):
        print(table.to_string(index=False))
    print(f"\nWritten: {output_dir / 'discretisation.csv'}")
    return 0
