"""`python -m harness can-log`: a co-simulated drive written as a recorded CAN log, frame by frame.

The plant FMU runs the manoeuvre with its realistic sensors (harness/cosim.py, no estimator);
its outputs are already what the CAN frames carry (each message sampled at its period, held,
on the J1939 grid of the DBC). Each message of the DBC is then sent at every multiple of its
period with the plant's values of the latest communication point, its signals computed from
the estimator inputs by the truck's CAN mapping (`truck_plant.can_mapping.signal_values`, the
inverse of what a replay computes) and encoded by cantools from raw integers; the identifier
has the DBC's priority and PGN and the source address of the mapping. A message faster than
the communication step (the 1 ms axle accelerometers at the default 10 ms) repeats the value
of the last communication point: run with `--step 0.001` for a fresh sample in every frame.

Beside the log, a table of the truth (`time` [s], the eight `*_true` forces [N] and the
plant's measured inputs) as CSV or Parquet.

Faults (reproducible from `seed`): dropped frames (each frame lost with a probability),
timestamp jitter (each frame delayed by a uniform 0..jitter s, the log kept in time order, as a
logger records arrivals), a message that stops at a time, a bus-off gap (no frame at all in a
time range). The first frame of each message is never dropped or delayed, so that a log starts
where the drive starts.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
import time as clock
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np
import pandas as pd

from truck_contract.signals import FORCE_NAMES, INPUT_NAMES
from truck_plant.can_mapping import load_can_mapping, signal_values
from truck_plant.j1939_profile import J1939Signal

from .can_frames import CanLogError, TruckMessages, load_dbc, open_writer
from .cosim import run_cosimulation
from .scenario import load_manoeuvre

LOG_START = 1_767_225_600.0  # s since 1970, 2026-01-01 00:00 UTC: the logs' absolute start time


@dataclass(frozen=True)
class LogFaults:
    """Faults written into a log (all off by default)."""

    drop_rate: float = 0.0                  # probability that a frame is lost, 0..1
    jitter: float = 0.0                     # s, largest delay of a frame's timestamp
    stop: tuple[str, float] | None = None   # (message, time [s]): no frame of it from then on
    bus_off: tuple[float, float] | None = None  # (start [s], duration [s]): no frame at all
    seed: int = 0

    def describe(self) -> str:
        parts = []
        if self.drop_rate:
            parts.append(f"{self.drop_rate:.1%} of frames dropped")
        if self.jitter:
            parts.append(f"timestamps delayed by up to {self.jitter * 1000:g} ms")
        if self.stop:
            parts.append(f"{self.stop[0]} stops at {self.stop[1]:g} s")
        if self.bus_off:
            parts.append(f"bus off from {self.bus_off[0]:g} s for {self.bus_off[1]:g} s")
        return ", ".join(parts) or "none"


def check_faults(faults: LogFaults, messages: TruckMessages, duration: float) -> None:
    """CanLogError if `--stop` names a message the log does not carry, or `--stop` or `--bus-off` starts
    outside the log's `duration` [s] (where it would change nothing)."""
    if faults.stop and faults.stop[0] not in messages.messages:
        raise CanLogError(f"--stop names the message {faults.stop[0]}, which the log does not carry; it carries "
                          + ", ".join(messages.messages))
    starts = {"--stop": faults.stop[1] if faults.stop else None,
              "--bus-off": faults.bus_off[0] if faults.bus_off else None}
    for option, start in starts.items():
        if start is not None and not 0.0 <= start < duration:
            raise CanLogError(f"{option} at {start:g} s is outside the log, which lasts {duration:g} s: give a time "
                              f">= 0 and < {duration:g} s")


def check_duration(duration: float, manoeuvre) -> None:
    """CanLogError if `--duration` is longer than the manoeuvre."""
    if duration > manoeuvre.duration:
        raise CanLogError(f"--duration {duration:g} s is longer than the {manoeuvre.name} manoeuvre: give a time > 0 "
                          f"and <= {manoeuvre.duration:g} s")


def _grid(signal) -> J1939Signal:
    """The DBC's signal as a grid (raw x factor + offset within its range; the whole raw range if it states none)."""
    lowest, highest = signal.offset, signal.offset + signal.scale * (2 ** signal.length - 1)
    return J1939Signal(signal.name, 0, signal.start, signal.length, signal.scale, signal.offset,
                       lowest if signal.minimum is None else signal.minimum,
                       highest if signal.maximum is None else signal.maximum, signal.unit or "", "")


def drive_frames(drive: pd.DataFrame, messages: TruckMessages, mapping, step: float, faults: LogFaults):
    """(time [s], identifier, data) of every frame of `drive` (cosim rows), in time order."""
    end = float(drive["time"].iloc[-1])
    check_faults(faults, messages, end)
    rng = np.random.default_rng(faults.seed)
    inputs = drive[list(INPUT_NAMES)].to_numpy(dtype=float)
    order = list(messages.messages.values())
    grids = {m.name: {name: _grid(m.dbc.get_signal_by_name(name)) for name in m.signals} for m in order}
    for m in order:
        if m.period <= 0.0:
            raise CanLogError(f"the DBC's message {m.name} states no GenMsgCycleTime: its period is needed")
    upcoming = [(0.0, position, 0) for position in range(len(order))]  # (time, message, frame number)
    pending: list[tuple[float, int, int, bytes]] = []  # frames delayed by jitter: (time, sequence, id, data)
    held: dict[tuple[str, str], float] = {}
    sequence = 0
    while upcoming:
        t, position, number = heapq.heappop(upcoming)
        message = order[position]
        following = (number + 1) * message.period
        if following <= end + 1e-9:
            heapq.heappush(upcoming, (following, position, number + 1))
        row = min(int(math.floor(t / step + 1e-6)), len(inputs) - 1)
        values = signal_values(mapping, message.name, dict(zip(INPUT_NAMES, inputs[row])), held)
        raw = {name: grids[message.name][name].raw(values[name]) for name in message.signals}
        for name, value in raw.items():  # what a receiver will hold (EEC1 uses EBC1's pedal)
            held[message.name, name] = grids[message.name][name].value(value)
        first = number == 0
        if not first and faults.drop_rate and rng.random() < faults.drop_rate:
            continue
        if faults.stop and message.name == faults.stop[0] and t >= faults.stop[1] - 1e-9:
            continue
        if faults.bus_off and faults.bus_off[0] - 1e-9 <= t < faults.bus_off[0] + faults.bus_off[1] - 1e-9:
            continue
        stamp = t + (rng.uniform(0.0, faults.jitter) if faults.jitter and not first else 0.0)
        data = message.dbc.encode(raw, scaling=False, padding=True, strict=True)
        heapq.heappush(pending, (stamp, sequence, message.identifier, data))
        sequence += 1
        while pending and pending[0][0] <= t:
            stamp, _, identifier, data = heapq.heappop(pending)
            yield stamp, identifier, data
    while pending:
        stamp, _, identifier, data = heapq.heappop(pending)
        yield stamp, identifier, data


def write_frames(frames, out: Path) -> int:
    """Write (time [s], identifier, data) frames to `out` (format by extension); returns the number written."""
    writer = open_writer(out, LOG_START)
    count = 0
    try:
        for t, identifier, data in frames:
            writer.on_message_received(can.Message(timestamp=LOG_START + t, arbitration_id=identifier,
                                                   is_extended_id=True, data=data))
            count += 1
    finally:
        writer.stop()
    return count


def write_truth(drive: pd.DataFrame, path: Path) -> Path:
    """`time`, the true forces and the measured inputs of the drive, as CSV or Parquet (by extension)."""
    columns = ["time", *(f"{name}_true" for name in FORCE_NAMES), *INPUT_NAMES, "speed"]
    table = drive[columns]
    units = drive.attrs.get("units", {})
    if path.suffix.lower() == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq
        arrow = pa.Table.from_pandas(table, preserve_index=False)
        arrow = arrow.replace_schema_metadata({**(arrow.schema.metadata or {}),
                                               b"units": str({c: units.get(c, "") for c in columns}).encode()})
        fields = [f.with_metadata({"unit": units.get(f.name, "")}) for f in arrow.schema]
        pq.write_table(arrow.cast(pa.schema(fields, metadata=arrow.schema.metadata)), path)
    else:
        renamed = table.rename(columns={c: f"{c} [{units.get(c, '')}]" if units.get(c) else c for c in columns})
        renamed.to_csv(path, index=False)
    return path


def truth_path(out: Path, truth: Path | None) -> Path:
    return truth if truth is not None else out.with_name(out.stem + "_truth.csv")


def main(plant_fmu: Path, dbc_path: Path, scenario: str, vehicle: str, out: Path, truth: Path | None,
         step: float, duration: float | None, sensor_seed: int, faults: LogFaults) -> int:
    started = clock.perf_counter()
    manoeuvre = load_manoeuvre(scenario, vehicle)
    if duration is not None:
        check_duration(duration, manoeuvre)
        manoeuvre = dataclasses.replace(manoeuvre, duration=duration)
    mapping = load_can_mapping(vehicle)
    messages = TruckMessages(load_dbc(dbc_path), mapping, dbc_path)
    check_faults(faults, messages, manoeuvre.duration)  # before the plant runs
    drive = run_cosimulation(plant_fmu, None, manoeuvre, {}, step=step, sensor_seed=sensor_seed)
    count = write_frames(drive_frames(drive, messages, mapping, step, faults), out)
    truth_file = write_truth(drive, truth_path(out, truth))
    print(f"wrote {out}: {count} frames, {manoeuvre.duration:g} s of {scenario} with {vehicle} "
          f"(faults: {faults.describe()}); the truth in {truth_file} ({clock.perf_counter() - started:.1f} s)")
    return 0
