"""A campaign's results on disk: one Parquet part file per finished run, merged into one table.

In the output folder:

- `parts/<key>.parquet`: one row per finished run, written (to a temporary name, then renamed)
  as soon as it comes back, so a campaign stopped at any point keeps every run that finished;
- `runs.parquet`: the merged table of the campaign's runs (one row per run), rewritten at the
  end of every invocation; `units.csv` beside it (and in the Parquet metadata, key `units`);
- `series/<key>.parquet`: each run's time series (`--keep-series`), with `time` [s].

`<key>` is the hash of the run's full configuration and the FMUs' GUIDs (`spec.run_key`). A
run whose part has status `ok` is done: started again, the campaign skips it; a failed run is
run again (its part is replaced).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from truck_contract.signals import FORCE_NAMES

from .spec import Campaign

RUN_COLUMNS = ("key", "scenario", "vehicle", "observer", "sensors", "sensor_seed", "road_seed", "step_s",
               "duration_s", "variant")
STATUS_COLUMNS = ("status", "message", "attempts", "wall_time_s", "worker", "worker_rss_MB", "plant_guid",
                  "estimator_guid")


def _write_atomically(frame: pd.DataFrame, target: Path) -> None:
    """`frame` as Parquet at `target`, under a temporary name first (a reader never sees half a file)."""
    temporary = target.with_suffix(".parquet.tmp")
    frame.to_parquet(temporary, index=False)
    os.replace(temporary, target)


class ResultStore:
    """The part files of one output folder."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.parts = self.folder / "parts"
        self.parts.mkdir(parents=True, exist_ok=True)

    def write(self, row: dict) -> None:
        """One finished run, atomically (a reader never sees half a file)."""
        _write_atomically(pd.DataFrame([row]), self.parts / f"{row['key']}.parquet")

    def write_series(self, key: str, series: pd.DataFrame) -> None:
        """The time series of run `key`, atomically."""
        folder = self.folder / "series"
        folder.mkdir(exist_ok=True)
        _write_atomically(series, folder / f"{key}.parquet")

    def _read_parts(self, columns=None) -> list[pd.DataFrame]:
        frames = []
        for part in sorted(self.parts.glob("*.parquet")):
            try:
                frames.append(pd.read_parquet(part, columns=columns))
            except (OSError, pa.ArrowException):  # a part cut short by a crash: that run is run again
                continue
        return frames

    def done_keys(self) -> set[str]:
        """Keys of the runs finished with status ok."""
        return {key for frame in self._read_parts(["key", "status"])
                for key, status in zip(frame["key"], frame["status"]) if status == "ok"}

    def table(self, campaign: Campaign) -> pd.DataFrame:
        """The campaign's finished runs, one row each, in the campaign's order, columns grouped."""
        frames = [f for f in self._read_parts() if not f.empty]
        if not frames:
            return pd.DataFrame(columns=list(RUN_COLUMNS + STATUS_COLUMNS))
        table = pd.concat(frames, ignore_index=True)
        order = {run.key: k for k, run in enumerate(campaign.runs)}
        table = table[table["key"].isin(order)]
        table = table.iloc[table["key"].map(order).argsort()].reset_index(drop=True)
        axes = [c for c in RUN_COLUMNS if c in table]
        perturbations = [c for c in table if c.startswith(("estimator.", "scale.", "bias.", "plant."))]
        errors = [c for c in table if c.split(".")[0] in FORCE_NAMES]
        status = [c for c in STATUS_COLUMNS if c in table]
        rest = [c for c in table if c not in axes + perturbations + errors + status]
        return table[axes + perturbations + errors + status + rest]

    def merge(self, campaign: Campaign) -> tuple[pd.DataFrame, Path]:
        """Write `runs.parquet` and `units.csv`; returns the table and the file."""
        table = self.table(campaign)
        units = {**campaign.units, "wall_time_s": "s", "worker_rss_MB": "MB"}
        for column in table:
            if column.split(".")[0] in FORCE_NAMES:
                measure = column.split(".", 1)[1]
                units[column] = "N" if measure.endswith("_N") else ""
        units = {c: units.get(c, "") for c in table}
        arrow = pa.Table.from_pandas(table, preserve_index=False)
        arrow = arrow.replace_schema_metadata({**(arrow.schema.metadata or {}), b"units": json.dumps(units).encode()})
        target = self.folder / "runs.parquet"
        temporary = target.with_suffix(".parquet.tmp")
        pq.write_table(arrow, temporary)
        os.replace(temporary, target)
        pd.Series(units, name="unit").rename_axis("column").to_csv(self.folder / "units.csv")
        return table, target
