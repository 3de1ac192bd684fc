"""Running a campaign on Dask: one task per run, results as they finish, a failed run retried once.

Each run is a task (`run_task`) that loads the two FMUs by path in its worker process (FMPy
extracts each instance into its own folder and removes it), co-simulates the manoeuvre
(`harness.cosim.run_cosimulation`) and returns one row: the run's axis values, its
perturbations, every column of `harness.metrics.error_table` for every force (as
`<force>.<column>`), its status and wall time, and the GUIDs of the FMUs it ran. A run that
fails (an FMU error, an exception in the task, a worker lost) comes back as a row with status
`failed` and the message; it is submitted once more, and recorded with the second attempt's
outcome, unless an FMU refused its set-up (a parameter out of range: `FmuSetupError`), which fails
the same way every time. Finished rows go to the `ResultStore` at once, so an interrupted campaign
keeps them.

The cluster: `--scheduler ADDRESS` connects to a running one (its workers must have this project
installed and read the FMUs at the same paths); otherwise a `LocalCluster` of `workers` worker
processes with one thread each starts here and stops at the end. Workers inherit this process's
environment (PYTHONPATH, the FMUs' Python).
"""

from __future__ import annotations

import dataclasses
import os
import signal
import socket
import threading
import time
from pathlib import Path

import psutil

from truck_contract.codes import SensorProfile
from truck_contract.signals import FORCE_NAMES

from ..fmu_runner import FmuInputError, FmuLog, FmuSetupError
from .progress import Progress
from .results import ResultStore, series_path
from .spec import Campaign, Run

RETRIES = 1  # a failed run is submitted once more
REPEATABLE = "_repeatable"  # a row's marker (not stored): the failure would repeat, no retry


def _message(exc: BaseException, log: FmuLog) -> str:
    """One line: the exception's first line and the FMU's own error messages."""
    first = (str(exc).splitlines() or [type(exc).__name__])[0]
    errors = [m for m in log.errors() if m not in first]
    return " | ".join([f"{type(exc).__name__}: {first}"] + errors)


def error_columns(frame, run: Run) -> dict:
    """Every column of `error_table` for every force, as `<force>.<column>`, after the settling time."""
    from ..cosim import estimates_of, static_axle_loads
    from ..metrics import error_table
    truth = frame[["time"] + [f"{n}_true" for n in FORCE_NAMES]]
    table = error_table(estimates_of(frame, run.observer), truth, FORCE_NAMES, t_from=run.settle_time_s,
                        static_axle_loads=static_axle_loads(run.vehicle, run.plant_values))
    return {f"{force}.{column}": float(value) for force, row in table.iterrows() for column, value in row.items()}


def simulate(run: Run, plant_fmu: Path, estimator_fmu: Path, log: FmuLog | None = None):
    """The co-simulation of one run, exactly as a single run with `harness.cosim` would do it."""
    from ..cosim import run_cosimulation
    from ..scenario import load_manoeuvre
    manoeuvre = dataclasses.replace(load_manoeuvre(run.scenario, run.vehicle), duration=run.duration_s)
    return run_cosimulation(plant_fmu, estimator_fmu, manoeuvre, {run.observer: run.estimator_values},
                            step=run.step_s, sensors=SensorProfile[run.sensors.upper()], sensor_seed=run.sensor_seed,
                            road_seed=run.road_seed, log=log, input_offsets=run.sensor_bias,
                            plant_parameters=run.plant_values)


def run_task(run: Run, plant_fmu: str, estimator_fmu: str, guids: tuple[str, str], series_dir: str | None) -> dict:
    """One run in a worker process; never raises for a run that fails (the row says why)."""
    from fmpy import read_model_description
    started = time.perf_counter()
    row = {"key": run.key, **run.axis_values(), **run.perturbation, "status": "ok", "message": "",
           "worker": f"{socket.gethostname()}:{os.getpid()}"}
    log = FmuLog()
    try:
        found = tuple(read_model_description(path).guid for path in (plant_fmu, estimator_fmu))
        if found != tuple(guids):
            raise RuntimeError(f"the FMUs at {plant_fmu}, {estimator_fmu} on this worker have GUIDs {found}, "
                               f"not the campaign's {tuple(guids)}")
        frame = simulate(run, Path(plant_fmu), Path(estimator_fmu), log)
        row.update(error_columns(frame, run))
        if series_dir is not None:
            frame.to_parquet(series_path(Path(series_dir), run.key), index=False)
    except Exception as exc:  # an FMU error or any other: recorded, the campaign goes on
        row.update(status="failed", message=_message(exc, log))
        row[REPEATABLE] = isinstance(exc, (FmuSetupError, FmuInputError))
    row["plant_guid"], row["estimator_guid"] = guids
    row["wall_time_s"] = time.perf_counter() - started
    row["worker_rss_MB"] = psutil.Process().memory_info().rss / 1e6  # the worker's memory after the run
    return row


def _failed_row(run: Run, exc: BaseException, guids) -> dict:
    """The row of a run whose task did not return (a worker lost, the task cancelled)."""
    return {"key": run.key, **run.axis_values(), **run.perturbation, "status": "failed",
            "message": f"{type(exc).__name__}: {(str(exc).splitlines() or [''])[0]}", "worker": "",
            "plant_guid": guids[0], "estimator_guid": guids[1], "wall_time_s": float("nan"),
            "worker_rss_MB": float("nan")}


def make_client(workers: int, scheduler: str | None):
    """A Dask client on the cluster at `scheduler`, or on a new local cluster of worker processes."""
    import logging

    import dask
    from distributed import Client, LocalCluster
    if scheduler is not None:
        return Client(scheduler, timeout="20s"), None
    # A lost worker fails its task at once; run_campaign's own retry submits it again (no third try).
    # A worker's memory grows with every run (each run extracts the Python FMUs into new folders, and
    # a Python FMU keeps a little of each for the life of the process: docs/hosts.md, Known limits); a paused
    # worker would wait for ever, so it is not paused but restarted by its nanny at 95 % of its
    # limit (its run fails and is retried once).
    # The worker processes start with SIGINT ignored, so Ctrl-C stops this process alone, which
    # keeps what has finished and closes the cluster (no traceback from every worker).
    main_thread = threading.current_thread() is threading.main_thread()  # signal handlers live there
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main_thread else None
    try:
        with dask.config.set({"distributed.scheduler.allowed-failures": 0, "distributed.worker.memory.pause": False,
                              "distributed.worker.memory.target": False, "distributed.worker.memory.spill": False}):
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                                   silence_logs=logging.ERROR)
    finally:
        if main_thread:
            signal.signal(signal.SIGINT, previous)
    return Client(cluster), cluster


def run_campaign(campaign: Campaign, store: ResultStore, workers: int, scheduler: str | None = None,
                 keep_series: bool = False, progress: Progress | None = None, client=None) -> dict[str, int]:
    """Run the runs of `campaign` that `store` has not got yet; returns counts (ok, failed, skipped).

    `client`: a Dask client to use (and leave open) instead of one made from `workers` / `scheduler`."""
    from distributed import as_completed
    done = store.done_keys()
    todo = [run for run in campaign.runs if run.key not in done]
    progress = progress or Progress(len(campaign.runs), skipped=len(campaign.runs) - len(todo))
    counts = {"ok": 0, "failed": 0, "skipped": len(campaign.runs) - len(todo)}
    if not todo:
        progress.close()
        return counts
    guids = (campaign.plant.guid, campaign.estimator.guid)
    series = str(store.series_dir(create=True)) if keep_series else None
    arguments = (str(campaign.plant.path), str(campaign.estimator.path), guids, series)
    own = client is None
    client, cluster = make_client(workers, scheduler) if own else (client, None)
    try:
        pending = {}

        def submit(run: Run, attempt: int, earlier: str = ""):
            future = client.submit(run_task, run, *arguments, key=f"run-{run.key}-{attempt}", pure=False)
            pending[future.key] = (run, attempt, earlier)
            return future

        stream = as_completed([submit(run, 1) for run in todo])
        for future in stream:
            run, attempt, earlier = pending.pop(future.key)
            try:
                row = future.result()
            except Exception as exc:  # the task did not return: a worker lost, a task killed
                row = _failed_row(run, exc, guids)
            future.release()
            repeatable = row.pop(REPEATABLE, False)
            if row["status"] != "ok" and attempt <= RETRIES and not repeatable:
                progress.retry(run, row["message"])
                stream.add(submit(run, attempt + 1, f"attempt {attempt} failed: {row['message']}"))
                continue
            if row["status"] == "ok" and earlier:
                row["message"] = earlier  # why it took another attempt
            row["attempts"] = attempt
            store.write(row)
            counts[row["status"]] += 1
            progress.finished(row)
    finally:
        if own:
            client.close()
        if cluster is not None:
            cluster.close()
        progress.close()
    return counts
