"""Soak test of the FMUs: one hour of simulated driving at 1 kHz, and instantiate/free cycles.

    python benchmarks/soak.py [--hours 1.0] [--step 0.001] [--fmu python native] [--cycles 60]

Builds the FMUs into a temporary folder and runs each estimator through FMPy in this process for
the simulated time, feeding the paper scenario's signals (mining truck) over and over with the
clock running on, as a long drive would: set the 16 inputs, read every output, fmi2DoStep.
Prints, per FMU, the wall time, the steps per second, the resident memory (RSS) at the start,
every simulated 10 minutes and at the end, and whether any output was not finite or any
error was logged.

Then the cycles: each Python FMU (estimator and plant) instantiated, initialised, stepped and
freed `--cycles` times, in a fresh process each way (FMPy, the FMU's own packages only): from
one unzip folder, from a folder extracted anew each time (as FMPy's `simulate_fmu` does), and
one instance reset with fmi2Reset (as a campaign's worker does). Each is measured over three
windows of `--cycles`; the first includes the rise of Python's allocator to its working size
(the packages the FMU imports for each new folder; it does not recur), the floor (RSS growth
below 6 MB over `--cycles` cycles) applies to the last, a leak showing in every window; and the
wall time of a cycle (instantiate or reset, initialise, 3 steps, free). Not part of the test
suite (it takes minutes).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fmu_build.archive import build  # noqa: E402
from fmu_build.native_fmu import build_native  # noqa: E402
from fmu_build.recipes import ESTIMATOR, PLANT  # noqa: E402
from harness.fmu_runner import FmuInstance  # noqa: E402
from truck_contract.signals import INPUT_NAMES  # noqa: E402
from truck_contract.vehicle import load_vehicle_parameters  # noqa: E402
from truck_plant.prescribed_forces import PaperScenario, generate  # noqa: E402

REPORT_EVERY = 600.0  # s of simulated time
CYCLES_FLOOR_MB = 6.0  # RSS growth over --cycles instantiate/free cycles of a Python FMU
WINDOWS = 3            # windows of --cycles cycles measured

CYCLES_CHILD = r"""
import json, os, shutil, sys, time
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

fmu_path, way, cycles, windows = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
md = read_model_description(fmu_path)
page = os.sysconf("SC_PAGE_SIZE")

def rss_mb():
    with open("/proc/self/statm") as stream:
        return int(stream.read().split()[1]) * page / 1e6

def instance(folder):
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="cycles", fmiCallLogger=None)
    fmu.instantiate(loggingOn=False)
    return fmu

def run(fmu):
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    for k in range(3):
        fmu.doStep(currentCommunicationPoint=k * 0.01, communicationStepSize=0.01)
    fmu.terminate()

one_folder = extract(fmu_path)
kept = instance(one_folder) if way == "reset" else None

def cycle():
    if way == "reset":
        kept.reset()
        run(kept)
    elif way == "one folder":
        fmu = instance(one_folder)
        run(fmu)
        fmu.freeInstance()
    else:  # extracted anew
        folder = extract(fmu_path)
        fmu = instance(folder)
        run(fmu)
        fmu.freeInstance()
        shutil.rmtree(folder)

cycle()
memory, started = [rss_mb()], time.perf_counter()
for _ in range(windows):
    for _ in range(cycles):
        cycle()
    memory.append(rss_mb())
print(json.dumps({"memory_MB": memory, "cycle_s": (time.perf_counter() - started) / (windows * cycles)}))
"""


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


def cycles_growth(path: Path, way: str, cycles: int) -> tuple[list[float], float]:
    """RSS growth [MB] of a fresh process in each window of `cycles` cycles of `way`, and the
    wall time of a cycle [s]."""
    environment = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # the FMU's own packages only
    done = subprocess.run([sys.executable, "-c", CYCLES_CHILD, str(path), way, str(cycles), str(WINDOWS)],
                          env=environment, capture_output=True, text=True, check=True)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    memory = result["memory_MB"]
    return [after - before for before, after in zip(memory, memory[1:])], result["cycle_s"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0, help="simulated time [h] (default: 1)")
    parser.add_argument("--step", type=float, default=1e-3, help="communication step [s] (default: 0.001)")
    parser.add_argument("--fmu", nargs="+", choices=["python", "native"], default=["python", "native"],
                        help="which estimator FMUs (default: both)")
    parser.add_argument("--cycles", type=int, default=60,
                        help="instantiate/free cycles per window of each Python FMU, 0: none (default: %(default)s)")
    parser.add_argument("--check", action="store_true", help="exit status 1 if a floor is missed")
    args = parser.parse_args(argv)
    missed = False
    with tempfile.TemporaryDirectory() as tmp:
        builders = {"python": lambda: build(ESTIMATOR, Path(tmp) / "python"),
                    "native": lambda: build_native(Path(tmp) / "native")}
        for name in args.fmu if args.hours > 0 else []:
            result = soak(builders[name](), args.hours, args.step)
            memory = result["memory_MB"]
            print(f"{name} estimator FMU: {args.hours:g} h at {args.step * 1e3:g} ms = {result['steps']} steps in "
                  f"{result['wall_s']:.0f} s ({result['steps_per_s']:.0f} steps/s, "
                  f"{result['steps_per_s'] * args.step:.0f} x real time)")
            print(f"  RSS: start {memory[0]:.1f} MB, end {memory[-1]:.1f} MB, growth {memory[-1] - memory[0]:+.1f} MB; "
                  f"every {REPORT_EVERY / 60:g} min: " + ", ".join(f"{m:.1f}" for m in memory))
            print(f"  non-finite samples: {result['non_finite_samples']}, FMU errors: {result['errors']}")
        if args.cycles > 0:
            print(f"RSS growth of a fresh process over each window of {args.cycles} instantiate/initialise/"
                  f"3 steps/free cycles (floor: < {CYCLES_FLOOR_MB:g} MB in the last window):")
        for recipe in (ESTIMATOR, PLANT) if args.cycles > 0 else ():
            path = build(recipe, Path(tmp) / "cycles")
            for way in ("one folder", "extracted anew", "reset"):
                growth, cycle_s = cycles_growth(path, way, args.cycles)
                met = growth[-1] < CYCLES_FLOOR_MB
                missed |= not met
                print(f"  {path.name}, {way}: " + ", ".join(f"{g:+.1f}" for g in growth) +
                      f" MB: {'met' if met else 'missed'}; {cycle_s * 1e3:.1f} ms per cycle")
    return 1 if args.check and missed else 0


if __name__ == "__main__":
    sys.exit(main())
