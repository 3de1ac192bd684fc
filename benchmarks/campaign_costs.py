"""What a large campaign costs, and where it saturates: the measured inputs and the model.

    python benchmarks/campaign_costs.py [--runs 100000] [--workers 100] [--duration 8] [--tasks 2000]

Measures on this machine, with the FMUs of `dist/` (build them first with `python build_fmu.py`):

- the run time of one run of `--duration` s simulated (step steer, road truck, 10 ms), in a
  process that keeps its FMU instances as a worker does (`run_one`, after one warm-up run);
- the cost per task of Dask itself: `--tasks` tasks that take a run as their argument and return
  a row of its size without running anything, on a local cluster of 2 worker processes (submit
  to result, one after the other through the scheduler and this client);
- the client's own cost per finished run: its part file written (`ResultStore.write`), and with
  `--keep-series` its time series; and per run at the start and end of an invocation: the
  finished runs read (`done_keys`) and the table merged (`merge`), over 2000 part files;
- the bytes that travel: a task's argument (the run), its result (the row, and the series), and
  the FMUs, once per worker.

Then the model for `--runs` runs on `--workers` workers, each one thread: the runs alone take
runs x run time / workers; the scheduler and this client each handle one run after the other, so
each caps the throughput at 1 / (its cost per run), and the workers saturate it beyond
run time / (cost per run) workers; resolving the file, reading the done runs and merging the
table cost their time per run once per invocation.
"""

from __future__ import annotations

import argparse
import pickle
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "fmu_src")]

from harness.campaign.execute import make_client, run_one  # noqa: E402
from harness.campaign.progress import duration_text  # noqa: E402
from harness.campaign.results import ResultStore  # noqa: E402
from harness.campaign.spec import load_campaign  # noqa: E402
from harness.fmu_runner import FmuInstances  # noqa: E402

PARTS = 2000  # part files for the start and end costs


def empty_task(run, row_bytes: int) -> bytes:
    """A task with a run's argument and a row's size of result, that runs nothing."""
    return b"x" * row_bytes


def per_task_seconds(campaign, row_bytes: int, tasks: int) -> float:
    """Dask's cost per task [s]: empty tasks one after the other, submit to result, on 2 workers."""
    from distributed import as_completed
    client, cluster = make_client(2, None)
    try:
        client.gather([client.submit(empty_task, campaign.runs[0], row_bytes, pure=False) for _ in range(10)])
        started = time.perf_counter()
        futures = [client.submit(empty_task, campaign.runs[k % len(campaign.runs)], row_bytes, pure=False)
                   for k in range(tasks)]
        for future in as_completed(futures):
            future.result()
            future.release()
        return (time.perf_counter() - started) / tasks
    finally:
        client.close()
        cluster.close()


def timed(function, repeat: int) -> float:
    started = time.perf_counter()
    for k in range(repeat):
        function(k)
    return (time.perf_counter() - started) / repeat


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100_000, help="runs of the campaign modelled (default: %(default)s)")
    parser.add_argument("--workers", type=int, default=100, help="workers modelled (default: %(default)s)")
    parser.add_argument("--duration", type=float, default=8.0, help="simulated time per run [s] (default: %(default)s)")
    parser.add_argument("--tasks", type=int, default=2000, help="empty tasks timed (default: %(default)s)")
    parser.add_argument("--plant", default=str(ROOT / "dist/TruckPlant.fmu"), help="default: %(default)s")
    parser.add_argument("--fmu", default=str(ROOT / "dist/ContactForceEstimator.fmu"), help="default: %(default)s")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        file = scratch / "costs.toml"
        file.write_text(f'duration = {args.duration}\n[axes]\nscenarios = ["step_steer"]\nvehicles = ["road_truck_18t"]\n'
                        f'sensor_seeds = [{", ".join(str(s) for s in range(1, PARTS + 1))}]\n')
        started = time.perf_counter()
        campaign = load_campaign(file, Path(args.plant), Path(args.fmu))
        resolve_s = (time.perf_counter() - started) / len(campaign.runs)
        guids = (campaign.plant.guid, campaign.estimator.guid)
        instances = FmuInstances(scratch / "fmus")
        run_one(campaign.runs[0], campaign.plant.path, campaign.estimator.path, guids, instances, False)  # warm-up
        row, series = run_one(campaign.runs[1], campaign.plant.path, campaign.estimator.path, guids, instances, True)
        instances.close()
        assert row["status"] == "ok", row["message"]
        run_s = row["wall_time_s"]
        row["attempts"] = 1
        sizes = {"run (task argument)": len(pickle.dumps(campaign.runs[1])), "row (task result)": len(pickle.dumps(row)),
                 "series (task result, --keep-series)": len(pickle.dumps(series)),
                 "FMUs (once per worker)": campaign.plant.path.stat().st_size + campaign.estimator.path.stat().st_size}
        store = ResultStore(scratch / "out")
        write_s = timed(lambda k: store.write({**row, "key": campaign.runs[k].key}), PARTS)
        series_s = timed(lambda k: store.write_series(campaign.runs[k].key, series), 200)
        done_s = timed(lambda k: store.done_keys(), 1) / PARTS
        merge_s = timed(lambda k: store.merge(campaign), 1) / PARTS
        task_s = per_task_seconds(campaign, sizes["row (task result)"], args.tasks)

    n, w = args.runs, args.workers
    print(f"measured on this machine ({args.duration:g} s simulated per run):")
    print(f"  run time: {run_s:.2f} s per run")
    print(f"  Dask, per task (empty tasks through the scheduler and this client): {task_s * 1e3:.2f} ms")
    print(f"  client, per finished run: part file {write_s * 1e3:.1f} ms, series {series_s * 1e3:.1f} ms")
    print(f"  per run and invocation: resolving {resolve_s * 1e3:.3f} ms, reading the done runs {done_s * 1e3:.2f} ms, "
          f"merging the table {merge_s * 1e3:.2f} ms")
    print("  bytes: " + ", ".join(f"{name} {size / 1e3:.1f} kB" for name, size in sizes.items()))
    for keep_series in (False, True):
        client_s = write_s + (series_s if keep_series else 0.0)
        limit_s = max(task_s, client_s)  # per run, whichever of the scheduler and the client is slower
        wall_s = max(n * run_s / w, n * limit_s)
        bound = "the runs" if n * run_s / w >= n * limit_s else "the client" if client_s >= task_s else "Dask"
        sent = n * (sizes["run (task argument)"] + sizes["row (task result)"] +
                    (sizes["series (task result, --keep-series)"] if keep_series else 0)) + w * sizes["FMUs (once per worker)"]
        print(f"\n{n} runs on {w} workers{' with --keep-series' if keep_series else ''}:")
        print(f"  runs: {duration_text(n * run_s / w)} ({n * run_s / 3600:.0f} CPU hours); through Dask "
              f"{duration_text(n * task_s)}, through the client {duration_text(n * client_s)} one after the other: "
              f"about {duration_text(wall_s)}, bound by {bound}")
        print(f"  saturates at about {run_s / limit_s:.0f} workers (run time / the slower of Dask's "
              f"{task_s * 1e3:.2f} ms and the client's {client_s * 1e3:.1f} ms per run)")
        print(f"  before the first run: resolving {duration_text(n * resolve_s)}, reading the done runs "
              f"{duration_text(n * done_s)}; after the last, merging {duration_text(n * merge_s)}")
        print(f"  network: {sent / 1e9:.2f} GB in all, {sent / wall_s / 1e6:.2f} MB/s on average")
    return 0


if __name__ == "__main__":
    sys.exit(main())
