"""`python -m harness campaign FILE.toml`: check the file, run what is not done yet, merge, summarise.

Exit status 0 when every run of the campaign has finished ok, 1 when some failed (each is in the
table with its message), 130 when interrupted (every finished run is kept: start the same command
again to resume). A campaign file with a mistake is refused before anything runs (exit status 2,
by the caller, from `CampaignError`).
"""

from __future__ import annotations

import sys
import time
from datetime import datetime
from pathlib import Path

import pandas as pd

from ..junit import Case, write_junit
from .execute import run_campaign
from .progress import Progress, Resolving, duration_text
from .results import ResultStore
from .spec import load_campaign
from .summary import write_summary


def main(file: Path, plant_fmu: Path, estimator_fmu: Path, out: Path | None, workers: int,
         scheduler: str | None, keep_series: bool, junit: Path | None = None) -> int:
    campaign = load_campaign(file, plant_fmu, estimator_fmu, progress=Resolving())
    started_at = datetime.now().astimezone()
    out = out if out is not None else Path("results/campaign") / Path(file).stem
    store = ResultStore(out)
    where = f"--scheduler {scheduler}" if scheduler else f"{workers} local worker processes"
    print(f"campaign {campaign.path.stem}: {len(campaign.runs)} runs on {where}; results in {out}", flush=True)
    started = time.perf_counter()
    done = store.done_keys()
    progress = Progress(len(campaign.runs), skipped=sum(run.key in done for run in campaign.runs))
    interrupted = False
    try:
        run_campaign(campaign, store, workers, scheduler, keep_series, progress)
    except KeyboardInterrupt:
        interrupted = True
    elapsed = time.perf_counter() - started
    table, path = store.merge(campaign)
    summary, sensitivities = write_summary(table, campaign, out, elapsed)
    ok = int((table["status"] == "ok").sum()) if not table.empty else 0
    failed = len(table) - ok
    print(f"\n{ok} of {len(campaign.runs)} runs ok, {failed} failed, {len(campaign.runs) - len(table)} not run; "
          f"{duration_text(elapsed)}", flush=True)
    if not sensitivities.empty:
        print("\n" + sensitivities.to_string(index=False, float_format=lambda v: f"{round(v, 2) + 0.0:.2f}"))
    print(f"\ntable: {path}\nsummary: {summary}")
    if junit is not None:
        print(f"JUnit XML: {write_junit(junit, f'campaign {campaign.path.stem}', junit_cases(table), elapsed, started_at)}")
    if interrupted:
        print("campaign interrupted: the finished runs are kept; run the same command again to resume", file=sys.stderr)
        return 130
    return 0 if failed == 0 and len(table) == len(campaign.runs) else 1


def junit_cases(table: pd.DataFrame) -> list[Case]:
    """One JUnit test case per run of the table: ok, or failed with its message."""
    cases = []
    for row in table.itertuples(index=False):
        name = f"{row.scenario}, {row.vehicle}, {row.observer}, {row.variant}, sensor seed {row.sensor_seed}, " \
               f"road seed {row.road_seed}, step {row.step_s:g} s"
        message = row.message if isinstance(row.message, str) and row.message else row.status
        cases.append(Case(name, str(row.variant), row.status == "ok", message,
                          seconds=float(row.wall_time_s) if pd.notna(row.wall_time_s) else 0.0))
    return cases

