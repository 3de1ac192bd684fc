"""Replay benchmark: CAN logs of 10 and 60 minutes through `replay`, frames per second and peak memory.

    python benchmarks/replay.py [--minutes 10 60] [--format .blf] [--fmu python|native]

Builds the FMUs and the DBC into a temporary folder, co-simulates one double lane change of the
road truck with realistic sensors (10 s, plant FMU), encodes it as can-log does and writes it
over and over with the clock running on until each log is as long as asked (a synthesised
long drive: 1360 frames per second of driving, 4.9 million in an hour). Each log is then
replayed in a fresh child process (the command's own code path, `replay_log`), which reports
its wall time, frames per second and peak resident memory (ru_maxrss, and RSS sampled every
second). Flat memory means the peak does not grow with the log's length. Not part of the test
suite (it takes minutes).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for folder in (ROOT, ROOT / "fmu_src"):
    sys.path.insert(0, str(folder))

from fmu_build.archive import build  # noqa: E402
from fmu_build.can_database import write_can_database  # noqa: E402
from fmu_build.native_fmu import build_native  # noqa: E402
from fmu_build.recipes import ESTIMATOR, PLANT  # noqa: E402
from harness.can_frames import TruckMessages, load_dbc  # noqa: E402
from harness.can_log import LogFaults, drive_frames, write_frames  # noqa: E402
from harness.cosim import run_cosimulation  # noqa: E402
from harness.scenario import load_manoeuvre  # noqa: E402
from truck_plant.can_mapping import load_can_mapping  # noqa: E402

VEHICLE, SCENARIO, STEP = "road_truck_18t", "double_lane_change", 0.01

CHILD = r"""
import json, resource, sys, threading, time
sys.path[:0] = [{root!r}, {root!r} + "/fmu_src"]
from pathlib import Path
from harness.can_replay import replay_log
from harness.configurations import load_observers
samples = []
def sample():
    while True:
        with open("/proc/self/statm") as stream:
            samples.append(int(stream.read().split()[1]) * 4096 / 1e6)
        time.sleep(1.0)
threading.Thread(target=sample, daemon=True).start()
started = time.perf_counter()
summary = replay_log(Path({log!r}), Path({dbc!r}), {vehicle!r}, Path({fmu!r}), Path({out!r}), {step!r},
                     observer=load_observers()["fmu_defaults"]["parameters"], quiet=True)
wall = time.perf_counter() - started
print(json.dumps({{"frames": summary["frames"], "duration_s": summary["duration_s"], "wall_s": wall,
                  "steps": summary["steps"], "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3,
                  "rss_samples_mb": samples}}))
"""


def long_frames(one_drive: list, drive_duration: float, minutes: float):
    """The frames of `one_drive` (t < drive_duration) again and again, the clock running on."""
    repeats = int(round(minutes * 60.0 / drive_duration))
    for k in range(repeats):
        offset = k * drive_duration
        for t, identifier, data in one_drive:
            yield offset + t, identifier, data


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, nargs="+", default=[10.0, 60.0], help="log lengths (default: 10 60)")
    parser.add_argument("--format", default=".blf", choices=[".blf", ".asc", ".mf4", ".log"])
    parser.add_argument("--fmu", default="python", choices=["python", "native"])
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        work = Path(folder)
        plant = build(PLANT, work / "plant")
        fmu = build(ESTIMATOR, work / "py") if args.fmu == "python" else build_native(work / "native")
        dbc = write_can_database(work)
        manoeuvre = load_manoeuvre(SCENARIO, VEHICLE)
        drive = run_cosimulation(plant, None, manoeuvre, {}, step=STEP)
        messages = TruckMessages(load_dbc(dbc), load_can_mapping(VEHICLE), dbc)
        one = [f for f in drive_frames(drive, messages, load_can_mapping(VEHICLE), STEP, LogFaults())
               if f[0] < manoeuvre.duration - 1e-9]
        print(f"one {manoeuvre.duration:g} s drive: {len(one)} frames ({len(one) / manoeuvre.duration:.0f} per s)")
        results = []
        for minutes in args.minutes:
            log = work / f"drive_{minutes:g}min{args.format}"
            started = time.perf_counter()
            count = write_frames(long_frames(one, manoeuvre.duration, minutes), log)
            written = time.perf_counter() - started
            print(f"wrote {log.name}: {count} frames, {log.stat().st_size / 1e6:.0f} MB in {written:.0f} s")
            code = CHILD.format(root=str(ROOT), log=str(log), dbc=str(dbc), vehicle=VEHICLE, fmu=str(fmu),
                                out=str(work / f"out_{minutes:g}"), step=STEP)
            done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
            if done.returncode != 0:
                print(done.stderr, file=sys.stderr)
                return 1
            result = json.loads(done.stdout.strip().splitlines()[-1])
            samples = result.pop("rss_samples_mb")
            result.update(minutes=minutes, frames_per_s=result["frames"] / result["wall_s"],
                          rss_after_first_10_percent_mb=(min(samples[len(samples) // 10:]),
                                                         max(samples[len(samples) // 10:])))
            results.append(result)
            print(f"replayed {minutes:g} min ({args.fmu} FMU): {result['frames']} frames in {result['wall_s']:.0f} s, "
                  f"{result['frames_per_s']:.0f} frames/s ({result['frames_per_s'] / (len(one) / manoeuvre.duration):.0f} s of driving per s, "
                  f"{result['steps']} estimator steps); peak RSS {result['peak_rss_mb']:.0f} MB, RSS after the first "
                  f"10 % of the run {result['rss_after_first_10_percent_mb'][0]:.0f}-"
                  f"{result['rss_after_first_10_percent_mb'][1]:.0f} MB")
            log.unlink()
        if len(results) > 1:
            print(f"peak RSS {results[0]['minutes']:g} min: {results[0]['peak_rss_mb']:.0f} MB, "
                  f"{results[-1]['minutes']:g} min: {results[-1]['peak_rss_mb']:.0f} MB "
                  f"(ratio {results[-1]['peak_rss_mb'] / results[0]['peak_rss_mb']:.2f} for "
                  f"{results[-1]['minutes'] / results[0]['minutes']:g} times the log)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
