"""What writing and replaying CAN logs share: the log formats, the DBC and the truck's messages in it.

Formats, by file extension: `.blf` (Vector binary logging format), `.asc` (Vector ASCII),
`.log` (Linux `candump -l`), all through python-can; `.mf4` (ASAM MDF 4.10, bus logging
layout `CAN_DataFrame`), through python-can's MF4 classes over asammdf (`mf4_logs.py`). Every
reader iterates lazily (python-can's BLF, ASC and candump readers read the file as they go;
the MF4 reader asks asammdf for 1000 records at a time from an open file), so memory does not
grow with the log. `cut_short` tells what a log's own records say is missing when it was cut or
damaged: a BLF header's object count, file size and stop time, ASC's end marker, the newline
that ends each candump line.

`TruckMessages` pairs the DBC's messages with a truck's CAN mapping: which (PGN, source
address) is which message, and the signals each estimator input needs. A DBC that lacks a
message or a signal the mapping needs is a `CanLogError` naming it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

from truck_plant.can_mapping import INPUT_SIGNALS, OPTIONAL_SIGNALS, CanMapping
from truck_plant.j1939_profile import frame_id, pgn_of

BUILT_DBC = "dist/truck_j1939.dbc"  # the trucks' CAN database as `python build_fmu.py` writes it
LOG_FORMATS = {".blf": "BLF", ".asc": "ASC", ".log": "candump", ".mf4": "MF4"}
READERS = {".blf": "BLFReader", ".asc": "ASCReader", ".log": "CanutilsLogReader", ".mf4": "MF4Reader"}  # python-can


class CanLogError(ValueError):
    """A log, a DBC or a mapping that cannot be used; the message says which and why, in one line."""


class ReplayGapError(CanLogError):
    """A replayed log had gaps longer than the limit, jumps of its time or damage; the outputs are written,
    these flagged; `summary` is the replay's summary."""

    def __init__(self, message: str, summary: dict) -> None:
        super().__init__(message)
        self.summary = summary


def log_format(path: Path) -> str:
    """The format name of a log path from its extension; CanLogError for another extension."""
    try:
        return LOG_FORMATS[path.suffix.lower()]
    except KeyError:
        raise CanLogError(f"{path}: not a CAN log extension ('{path.suffix}'); use "
                          + ", ".join(f"{ext} ({name})" for ext, name in LOG_FORMATS.items())) from None


def load_dbc(path: Path):
    """The cantools database of `path`; CanLogError if it is missing or not a DBC."""
    import cantools
    if not path.is_file():
        raise CanLogError(f"{path} not found: `python build_fmu.py` writes the trucks' DBC, {BUILT_DBC}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return cantools.database.load_file(str(path), database_format="dbc", strict=False)
    except Exception as exc:  # cantools' parse errors, a binary file, bad encoding
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise CanLogError(f"{path} is not a DBC file cantools can read: {first}") from None


@dataclass(frozen=True)
class TruckMessage:
    """A message of the DBC as this truck sends it."""

    name: str
    dbc: object            # cantools Message
    pgn: int
    priority: int
    source_address: int
    period: float          # s, the DBC's GenMsgCycleTime (0 if it states none)
    signals: tuple[str, ...]

    @property
    def identifier(self) -> int:
        return frame_id(self.priority, self.pgn, self.source_address)


class TruckMessages:
    """The messages a truck's mapping needs, found in a DBC."""

    def __init__(self, database, mapping: CanMapping, dbc_path: Path) -> None:
        needed: dict[str, list[str]] = {}
        for pairs in INPUT_SIGNALS.values():
            for message, signal in pairs:
                needed.setdefault(message, [])
                if signal not in needed[message]:
                    needed[message].append(signal)
        by_name = {m.name: m for m in database.messages}
        self.messages: dict[str, TruckMessage] = {}
        for name, signals in needed.items():
            users = ", ".join(n for n, pairs in INPUT_SIGNALS.items() if any(m == name for m, _ in pairs))
            message = by_name.get(name)
            if message is None:
                raise CanLogError(f"the DBC {dbc_path} has no message {name}, which the estimator inputs {users} need")
            present = {sig.name for sig in message.signals}
            signals = [s for s in signals if s in present or (name, s) not in OPTIONAL_SIGNALS]
            missing = [s for s in signals if s not in present]
            if missing:
                raise CanLogError(f"the DBC's message {name} has no signal {', '.join(missing)} "
                                  f"(needed for {users})")
            if not message.is_extended_frame:
                raise CanLogError(f"the DBC's message {name} has an 11-bit identifier, not a J1939 one")
            self.messages[name] = TruckMessage(
                name, message, pgn_of(message.frame_id), (message.frame_id >> 26) & 0x7,
                mapping.source_addresses[name], (message.cycle_time or 0) / 1000.0, tuple(signals))
        self.by_key = {(m.pgn, m.source_address): m for m in self.messages.values()}
        # message -> the estimator inputs computed from it (EBC1: T_f and, with EEC1, T_r)
        self.inputs_of = {name: tuple(n for n, pairs in INPUT_SIGNALS.items() if any(m == name for m, _ in pairs))
                          for name in self.messages}


def open_reader(path: Path):
    """A lazy iterator over the frames of `path` (python-can `Message`s); CanLogError if it cannot be opened."""
    kind = log_format(path)
    if not path.is_file():
        raise CanLogError(f"{path} not found")
    import can  # here, not at the top: python-can (with asammdf) takes seconds to import, --help should not
    try:
        if path.suffix.lower() == ".mf4":
            from .mf4_logs import StreamingMF4Reader
            return StreamingMF4Reader(path)
        return getattr(can, READERS[path.suffix.lower()])(str(path))
    except Exception as exc:  # each reader raises its own error on a file that is not its format
        raise CanLogError(f"{path} is not a readable {kind} log (not one, or cut or damaged): "
                          f"{type(exc).__name__}: {exc}") from None


ASC_END = b"end triggerblock"  # the last line of a whole ASC file (lower case)


def cut_short(path: Path, reader, frames: int, last_stamp: float | None, tolerance: float) -> list[str]:
    """What the log's own records say it lacks, one sentence each (none for a whole log), after `frames`
    frames read, the last stamped `last_stamp` [s since 1970]: a BLF whose header counts other than
    `frames` objects (objects other than CAN frames, which python-can skips, count there too), states
    another file size, or a stop time that is no date or more than `tolerance` [s] away from the last
    frame; an ASC file without its end marker; a candump file whose last line has no end."""
    size = path.stat().st_size
    with path.open("rb") as file:
        file.seek(max(0, size - 256))
        tail = file.read()
    kind = log_format(path)
    found = []
    if kind == "BLF":
        if reader.object_count != frames:
            found.append(f"its header counts {reader.object_count} objects, the file holds {frames} frames")
        if reader.file_size != size:
            found.append(f"its header states {reader.file_size} bytes, the file has {size}")
        if reader.start_timestamp and not reader.stop_timestamp:  # python-can reads a date that is none as 0
            found.append("its header's stop time is not a date")
        elif reader.stop_timestamp and last_stamp is not None and abs(reader.stop_timestamp - last_stamp) > tolerance:
            found.append(f"its header's stop time is {reader.stop_timestamp - reader.start_timestamp:.3f} s, the "
                         f"last frame is at {last_stamp - reader.start_timestamp:.3f} s")
    elif kind == "ASC" and not tail.rstrip().lower().endswith(ASC_END):
        found.append("it does not end with `End TriggerBlock`")
    elif kind == "candump" and size and not tail.endswith(b"\n"):
        found.append("its last line has no end")
    return found


def open_writer(path: Path, start_timestamp: float):
    """A python-can writer for `path` by its extension (`.blf`, `.asc`, `.log`, `.mf4`)."""
    import can
    suffix = path.suffix.lower()
    log_format(path)
    if suffix == ".mf4":
        from .mf4_logs import BatchedMF4Writer
        return BatchedMF4Writer(path, start_timestamp)
    if suffix == ".blf":
        return can.BLFWriter(str(path))
    if suffix == ".asc":
        return can.ASCWriter(str(path))
    return can.CanutilsLogWriter(str(path), channel="can0")
