"""Cost of one communication step of the estimator FMU under FMPy, against an empty FMU.

    python benchmarks/step_cost.py [--steps 3000] [--rounds 7]

Builds dist/ContactForceEstimator.fmu (through build_fmu.py) and an FMU with the same
variables and an empty do_step (empty_estimator_shell_fmu.py), then runs both in this
process, alternating rounds, on the paper's scenario at a 10 ms step. One communication step
is what a master does each step: fmi2SetReal of the 16 inputs, fmi2GetReal of the 11 real
outputs, fmi2GetInteger and fmi2GetBoolean of the diagnostics, fmi2DoStep. Prints the median
cost per step of each, their ratio (floor: at most 2) and the core's own cost without FMI.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import build_fmu  # noqa: E402
from harness.fmu_runner import FmuInstance  # noqa: E402
from truck_plant.prescribed_forces import PaperScenario, generate  # noqa: E402
from truck_contact_forces import (DERIVATIVE_NAMES, FORCE_NAMES, INPUT_NAMES, ContactForceEstimator,  # noqa: E402
                                  load_vehicle_parameters)


def build_shell(dist: Path) -> Path:
    """The empty FMU, built like the estimator (same packages, guard and model description)."""
    recipe = dataclasses.replace(build_fmu.ESTIMATOR, model_identifier="EmptyEstimatorShell",
                                 script=Path(__file__).with_name("empty_estimator_shell_fmu.py"),
                                 summary="Benchmark baseline: the estimator's interface without its numerics")
    return build_fmu.build(recipe, dist)


class SteppedFmu:
    """One instance, initialised, that steps through the input rows on demand."""

    def __init__(self, path: Path, name: str, start_values: dict, rows: np.ndarray, h: float) -> None:
        self.fmu = FmuInstance(path, name)
        self.inputs = self.fmu.value_references(INPUT_NAMES)
        self.reals = self.fmu.value_references(list(FORCE_NAMES) + list(DERIVATIVE_NAMES))
        self.status, self.valid = self.fmu.value_references(["estimator_status", "estimate_valid"])
        self.rows, self.h, self.k = rows, h, 0
        slave = self.fmu.slave
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        self.fmu.set_start_values(start_values)
        slave.exitInitializationMode()

    def run(self, steps: int) -> float:
        """Seconds per communication step over `steps` steps."""
        slave, rows, h = self.fmu.slave, self.rows, self.h
        started = time.perf_counter()
        for _ in range(steps):
            k = self.k % len(rows)
            slave.setReal(self.inputs, rows[k])
            slave.getReal(self.reals)
            slave.getInteger([self.status])
            slave.getBoolean([self.valid])
            slave.doStep(self.k * h, h)
            self.k += 1
        return (time.perf_counter() - started) / steps


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="steps per round")
    parser.add_argument("--rounds", type=int, default=7, help="alternating rounds per FMU")
    args = parser.parse_args(argv)

    vehicle = load_vehicle_parameters("mining_truck_76t")
    h = 0.01
    signals = generate(PaperScenario(duration=600.0), h, vehicle)  # long enough never to wrap in time
    rows = signals[list(INPUT_NAMES)].to_numpy().tolist()
    with tempfile.TemporaryDirectory() as tmp:
        estimator_path = build_fmu.build_estimator(Path(tmp) / "estimator")
        shell_path = build_shell(Path(tmp) / "shell")
        start = dataclasses.asdict(vehicle)
        estimator = SteppedFmu(estimator_path, "estimator", start, rows, h)
        shell = SteppedFmu(shell_path, "shell", start, rows, h)
        estimator.run(200), shell.run(200)  # warm-up
        costs = {"estimator": [], "empty": []}
        for _ in range(args.rounds):
            costs["estimator"].append(estimator.run(args.steps))
            costs["empty"].append(shell.run(args.steps))
        estimator.fmu.close(), shell.fmu.close()

    core = ContactForceEstimator(vehicle)
    array_rows = np.asarray(rows[: args.steps])
    started = time.perf_counter()
    for k, row in enumerate(array_rows):
        core.update(k * h, row)
    core_cost = (time.perf_counter() - started) / len(array_rows)

    est, empty = np.median(costs["estimator"]), np.median(costs["empty"])
    print(f"communication step under FMPy (median of {args.rounds} rounds x {args.steps} steps):")
    print(f"  ContactForceEstimator.fmu : {est * 1e6:8.1f} us/step")
    print(f"  empty FMU, same variables : {empty * 1e6:8.1f} us/step")
    print(f"  ratio                     : {est / empty:8.2f}   (floor: <= 2)")
    print(f"  core alone, no FMI        : {core_cost * 1e6:8.1f} us/step")
    return 0 if est / empty <= 2.0 else 1


if __name__ == "__main__":
    sys.exit(main())
