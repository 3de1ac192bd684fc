"""Scaling of a campaign on Dask: the same small campaign on 1 and on 2 worker processes.

    python benchmarks/campaign_scaling.py [--rounds 2] [--runs 12] [--duration 3] [--check]

The campaign: step steer, road truck, super-twisting (tuned), realistic sensors, 10 ms,
`--duration` s per run, `--runs` runs (seeds of the sensor noise and two variants). Both
clusters are started first (their start-up is printed apart) and warmed up (each worker imports
the harness and runs one short run). Then rounds alternate 1 worker, 2 workers and a plain loop
(`run_task` and the same part file per run, no Dask) in a fresh process of its own after one
warm-up run (this process holds the clusters' schedulers), once in the environment Dask's nanny
gives its workers (one BLAS thread: `OPENBLAS_NUM_THREADS=1` and the like) and once in this one,
so that a change of the machine's load hits them alike. Printed: the wall time of each
configuration (the median of the rounds), the speed-up of 2 workers over 1 (floor 1.7 on 2
cores: `--check` exits 1 below it), the overhead per run of a Dask task over the plain loop in
the same environment, (1 worker - plain) / runs, a worker's memory growth per run, and the cores
the workers got (their CPU time over the wall time). The load average before and after is
printed: other processes on the machine lower the speed-up.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "fmu_src")]

from harness.campaign.execute import make_client, run_campaign, run_task  # noqa: E402
from harness.campaign.progress import Progress  # noqa: E402
from harness.campaign.results import ResultStore  # noqa: E402
from harness.campaign.spec import load_campaign  # noqa: E402

FLOOR = 1.7  # speed-up of 2 workers over 1, on 2 cores


class Quiet:
    """A progress stream that swallows the lines (the benchmark prints its own)."""

    def write(self, text):
        pass

    def flush(self):
        pass


def campaign_file(folder: Path, name: str, runs: int, duration: float) -> Path:
    seeds = list(range(1, runs // 2 + 1))
    path = folder / f"{name}.toml"
    path.write_text(f"""description = "scaling benchmark"
duration = {duration}
[axes]
scenarios = ["step_steer"]
vehicles = ["road_truck_18t"]
observers = ["fmu_defaults"]
sensor_seeds = {seeds}
[[variants]]
name = "nominal"
[[variants]]
name = "mass x1.2"
estimator_parameters = {{ m = {{ factor = 1.2 }} }}
""")
    return path


CORES = {}  # configuration: cores its worker processes got, per round (their CPU time over the wall time)
SCHEDULING = []  # 1 worker, per round: Dask's time per run beyond the run itself [s]
INSIDE = []      # 1 worker, per round: the runs' own time in the worker [s]


def worker_cpu_seconds(client) -> float:
    """User and system CPU time of the client's worker processes so far [s]."""
    import psutil
    times = [psutil.Process(pid).cpu_times() for pid in client.run(os.getpid).values()]
    return sum(t.user + t.system for t in times)


def timed_dask(campaign, client, folder: Path) -> float:
    store = ResultStore(folder)
    cpu = worker_cpu_seconds(client)
    started = time.perf_counter()
    counts = run_campaign(campaign, store, 0, client=client, progress=Progress(len(campaign.runs), stream=Quiet()))
    elapsed = time.perf_counter() - started
    assert counts["ok"] == len(campaign.runs), counts
    if len(client.scheduler_info()["workers"]) == 1:  # the runs' own time in the worker, without Dask's
        import pandas as pd
        inside = sum(pd.read_parquet(part).wall_time_s.iloc[0] for part in (folder / "parts").glob("*.parquet"))
        SCHEDULING.append((elapsed - inside) / len(campaign.runs))
        INSIDE.append(inside)
    CORES.setdefault(len(client.scheduler_info()["workers"]), []).append((worker_cpu_seconds(client) - cpu) / elapsed)
    return elapsed


def memory_growth(folders: list[Path]) -> float:
    """Growth of a worker's memory per run [MB]: (largest - smallest) / (runs - 1) of each worker, averaged."""
    import pandas as pd
    rows = pd.concat([pd.read_parquet(p) for folder in folders for p in (folder / "parts").glob("*.parquet")])
    growth = [(g.worker_rss_MB.max() - g.worker_rss_MB.min()) / (len(g) - 1) for _, g in rows.groupby("worker")
              if len(g) > 1]
    return statistics.mean(growth)


def worker_environment() -> dict:
    """What Dask's nanny sets in a worker's environment (one BLAS thread, malloc trimming)."""
    import dask
    return {k: str(v) for k, v in dask.config.get("distributed.nanny.pre-spawn-environ").items()}


def plain_loop(file: Path, folder: Path, plant: str, fmu: str, like_a_worker: bool) -> float:
    """The campaign's runs one after the other in a fresh process (no scheduler threads in it),
    in this environment or in a Dask worker's (`like_a_worker`)."""
    environment = {**os.environ, **(worker_environment() if like_a_worker else {})}
    result = subprocess.run([sys.executable, __file__, "--plain-loop", str(file), str(folder), "--plant", plant,
                             "--fmu", fmu], capture_output=True, text=True, check=True, env=environment)
    return float(result.stdout.split()[-1])


def timed_loop(campaign, folder: Path) -> float:
    store = ResultStore(folder)
    guids = (campaign.plant.guid, campaign.estimator.guid)
    started = time.perf_counter()
    for run in campaign.runs:
        row = run_task(run, str(campaign.plant.path), str(campaign.estimator.path), guids, None)
        assert row["status"] == "ok", row["message"]
        row["attempts"] = 1
        store.write(row)
    return time.perf_counter() - started


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=2, help="rounds of each configuration (default: %(default)s)")
    parser.add_argument("--runs", type=int, default=12, help="runs in the campaign, even (default: %(default)s)")
    parser.add_argument("--duration", type=float, default=3.0, help="simulated time per run [s] (default: %(default)s)")
    parser.add_argument("--plant", default=str(ROOT / "dist/TruckPlant.fmu"), help="default: %(default)s")
    parser.add_argument("--fmu", default=str(ROOT / "dist/ContactForceEstimator.fmu"), help="default: %(default)s")
    parser.add_argument("--check", action="store_true", help=f"exit status 1 if the speed-up is below {FLOOR}")
    parser.add_argument("--plain-loop", nargs=2, metavar=("FILE", "OUT"), help=argparse.SUPPRESS)  # the child
    args = parser.parse_args()
    if args.plain_loop:  # one warm-up run (imports, first extraction), then the campaign timed
        campaign = load_campaign(Path(args.plain_loop[0]), Path(args.plant), Path(args.fmu))
        timed_loop(dataclasses.replace(campaign, runs=campaign.runs[:1]), Path(args.plain_loop[1]) / "warm")
        print(f"{timed_loop(campaign, Path(args.plain_loop[1]) / 'timed'):.6f}")
        return 0
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        campaign = load_campaign(campaign_file(scratch, "scaling", args.runs, args.duration), Path(args.plant),
                                 Path(args.fmu))
        warm_up = load_campaign(campaign_file(scratch, "warm_up", 2, 1.5), Path(args.plant), Path(args.fmu))
        clients, startup = {}, {}
        for workers in (1, 2):
            started = time.perf_counter()
            clients[workers] = make_client(workers, None)
            startup[workers] = time.perf_counter() - started
            timed_dask(warm_up, clients[workers][0], scratch / f"warm{workers}")  # each worker runs one
        names = {1: "Dask, 1 worker", 2: "Dask, 2 workers", 0: "plain loop, Dask's worker environment",
                 -1: "plain loop, this environment"}
        times = {configuration: [] for configuration in names}
        try:
            for k in range(args.rounds):
                for configuration in names:
                    folder = scratch / f"round{k}-{configuration}"
                    times[configuration].append(
                        plain_loop(campaign.path, folder, args.plant, args.fmu, configuration == 0)
                        if configuration <= 0 else timed_dask(campaign, clients[configuration][0], folder))
                    print(f"round {k + 1}, {names[configuration]}: {times[configuration][-1]:.2f} s", flush=True)
            growth = memory_growth([scratch / f"round{k}-{w}" for k in range(args.rounds) for w in (1, 2)])
        finally:
            for client, cluster in reversed(clients.values()):  # the last made first: each restores the
                client.close()                                 # logging level it found
                cluster.close()
    load_after = os.getloadavg()
    one, two, plain, own = (statistics.median(times[w]) for w in (1, 2, 0, -1))
    speed_up = one / two
    n = len(campaign.runs)
    print(f"\n{n} runs of {args.duration:g} s simulated (step steer, road truck, 10 ms), median of {args.rounds} "
          f"rounds, {os.cpu_count()} cores")
    print(f"load average (1 min) before {load_before[0]:.2f}, after {load_after[0]:.2f}")
    print(f"cluster start-up: 1 worker {startup[1]:.1f} s, 2 workers {startup[2]:.1f} s (not in the times below)")
    print(f"plain loop, one process:  {plain:.2f} s ({plain / n:.3f} s per run) with Dask's worker environment "
          f"{worker_environment()}; {own:.2f} s without")
    print(f"Dask, 1 worker:           {one:.2f} s ({one / n:.3f} s per run)")
    print(f"Dask, 2 workers:          {two:.2f} s")
    print(f"speed-up 2 over 1 worker: {speed_up:.2f} (floor {FLOOR}) {'PASS' if speed_up >= FLOOR else 'FAIL'}")
    got = {workers: statistics.median(CORES[workers]) for workers in (1, 2)}
    print(f"cores the workers got (their CPU time / wall time, median): 1 worker {got[1]:.2f}, 2 workers "
          f"{got[2]:.2f}; ratio {got[2] / got[1]:.2f}")
    print(f"overhead of a Dask task over the plain loop (same environment): {(one - plain) / n * 1e3:.0f} ms per run "
          f"({100 * (one - plain) / plain:.1f} %)")
    inside = statistics.median(INSIDE[1:])  # the first 1-worker call is the warm-up
    print(f"of which Dask itself (submit to result, beyond the run): {statistics.median(SCHEDULING[1:]) * 1e3:.0f} ms "
          f"per run; the runs themselves took {inside:.2f} s in the worker against {plain:.2f} s in a plain process "
          f"({100 * (inside - plain) / plain:+.1f} %)")
    print(f"a worker's memory grows by {growth:.1f} MB per run (each run extracts the Python FMUs anew)")
    return 1 if args.check and speed_up < FLOOR else 0


if __name__ == "__main__":
    sys.exit(main())
