"""Soak test of the estimator FMUs: one hour of simulated driving at 1 kHz, memory and wall time.

    python benchmarks/soak.py [--hours 1.0] [--step 0.001] [--fmu python native]

Builds the FMUs into a temporary folder and runs each through FMPy in this process for the
simulated time, feeding the paper scenario's signals (mining truck) over and over with the
clock running on, as a long drive would: set the 16 inputs, read every output, fmi2DoStep.
Prints, per FMU, the wall time, the steps per second, the resident memory (RSS) at the start,
every simulated 10 minutes and at the end, and whether any output was not finite or any
error was logged. Not part of the test suite (it takes minutes).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmu_build.archive import build  # noqa: E402
from fmu_build.native_fmu import build_native  # noqa: E402
from fmu_build.recipes import ESTIMATOR  # noqa: E402
from harness.fmu_runner import FmuInstance  # noqa: E402
from truck_contract.signals import INPUT_NAMES  # noqa: E402
from truck_contract.vehicle import load_vehicle_parameters  # noqa: E402
from truck_plant.prescribed_forces import PaperScenario, generate  # noqa: E402

REPORT_EVERY = 600.0  # s of simulated time


def resident_megabytes() -> float:
    with open("/proc/self/statm") as stream:
        pages = int(stream.read().split()[1])
    return pages * 4096 / 1e6


def soak(path: Path, hours: float, step: float) -> dict:
    vehicle = load_vehicle_parameters("mining_truck_76t")
    rows = generate(PaperScenario(), step, vehicle)[list(INPUT_NAMES)].to_numpy().tolist()[1:]
    fmu = FmuInstance(path, "soak", logging_on=False)
    outputs = fmu.names("output")
    write, read = fmu.writer(list(INPUT_NAMES)), fmu.reader(outputs)
    fmu.initialise(0.0, hours * 3600.0, dataclasses.asdict(vehicle))
    steps = int(round(hours * 3600.0 / step))
    per_report = int(round(REPORT_EVERY / step))
    memory, non_finite = [resident_megabytes()], 0
    started = time.perf_counter()
    try:
        for k in range(steps):
            write(rows[k % len(rows)])
            values = read()
            non_finite += not all(math.isfinite(v) for v in values if isinstance(v, float))
            fmu.do_step(k * step, step)
            if (k + 1) % per_report == 0:
                memory.append(resident_megabytes())
    finally:
        fmu.close()
    wall = time.perf_counter() - started
    return {"steps": steps, "wall_s": wall, "steps_per_s": steps / wall, "memory_MB": memory,
            "non_finite_samples": non_finite, "errors": len(fmu.log.errors())}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0, help="simulated time [h] (default: 1)")
    parser.add_argument("--step", type=float, default=1e-3, help="communication step [s] (default: 0.001)")
    parser.add_argument("--fmu", nargs="+", choices=["python", "native"], default=["python", "native"],
                        help="which estimator FMUs (default: both)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        builders = {"python": lambda: build(ESTIMATOR, Path(tmp) / "python"),
                    "native": lambda: build_native(Path(tmp) / "native")}
        for name in args.fmu:
            result = soak(builders[name](), args.hours, args.step)
            memory = result["memory_MB"]
            print(f"{name} estimator FMU: {args.hours:g} h at {args.step * 1e3:g} ms = {result['steps']} steps in "
                  f"{result['wall_s']:.0f} s ({result['steps_per_s']:.0f} steps/s, "
                  f"{result['steps_per_s'] * args.step:.0f} x real time)")
            print(f"  RSS: start {memory[0]:.1f} MB, end {memory[-1]:.1f} MB, growth {memory[-1] - memory[0]:+.1f} MB; "
                  f"every {REPORT_EVERY / 60:g} min: " + ", ".join(f"{m:.1f}" for m in memory))
            print(f"  non-finite samples: {result['non_finite_samples']}, FMU errors: {result['errors']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
