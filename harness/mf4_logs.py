"""MF4 CAN logs (ASAM MDF 4, bus logging layout) read in constant memory and written in batches.

python-can's MF4 classes over asammdf, with two changes. Reading: asammdf opens a path through
`mmap`, whose pages count in the resident memory as the log is read, and by default scans
every frame's identifier when it opens a bus-logging file (`process_bus_logging`), holding
them all; `StreamingMF4Reader` hands asammdf an open file instead and skips that scan, so the
frames come 1000 at a time (python-can's chunks) with flat memory; a file asammdf cannot open (a cut
or damaged one) raises its error without leaving a half-built asammdf object behind. Writing:
`BatchedMF4Writer` appends 10,000 records per asammdf `extend` instead of one.
"""

from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

import can
import numpy as np
from asammdf import MDF
from asammdf.blocks.mdf_v4 import MDF4
from can.io.generic import BinaryIOMessageReader


class StreamingMF4Reader(can.MF4Reader):
    """python-can's MF4 reader over an open file, without asammdf's identifier scan."""

    def __init__(self, path: str | Path) -> None:
        # not MF4Reader.__init__, which hands asammdf the path (mapped, scanned); the base class opens the file
        BinaryIOMessageReader.__init__(self, path, mode="rb")
        try:
            self._mdf = MDF(self.file, process_bus_logging=False)
        except Exception as exc:
            _close_half_built(exc)
            self.file.close()
            raise
        self._start_timestamp = self._mdf.header.start_time.timestamp()


def _close_half_built(exc: Exception) -> None:
    """Mark closed the asammdf MDF4 object whose file failed to open in the frames of `exc`: it has no
    header yet, so that its `__del__` (asammdf's `close`) would print an AttributeError when it is collected."""
    traceback = exc.__traceback__
    while traceback is not None:
        instance = traceback.tb_frame.f_locals.get("self")
        if isinstance(instance, MDF4) and not hasattr(instance, "header"):
            instance._tempfile.close()
            instance._closed = True
        traceback = traceback.tb_next


class BatchedMF4Writer(can.MF4Writer):
    """python-can's MF4 writer (ASAM bus logging, `CAN_DataFrame`) with records appended in batches
    (asammdf's `extend` once per 10,000 frames instead of per frame) and a stated start time."""

    BATCH = 10_000

    def __init__(self, path: Path, start_timestamp: float) -> None:
        super().__init__(str(path), compression_level=0)
        self._start_time = self.last_timestamp = start_timestamp
        self._mdf.header.start_time = datetime.fromtimestamp(start_timestamp, timezone.utc)
        self._records = np.zeros(self.BATCH, dtype=self._std_buffer.dtype)
        self._times = np.zeros(self.BATCH)
        self._count = 0

    def on_message_received(self, msg: can.Message) -> None:
        if msg.is_error_frame or msg.is_remote_frame or msg.is_fd:
            super().on_message_received(msg)
            return
        record = self._records[self._count]
        record["CAN_DataFrame.BusChannel"] = 1
        record["CAN_DataFrame.ID"] = msg.arbitration_id
        record["CAN_DataFrame.IDE"] = int(msg.is_extended_id)
        record["CAN_DataFrame.Dir"] = 0
        record["CAN_DataFrame.DLC"] = msg.dlc
        record["CAN_DataFrame.DataLength"] = len(msg.data)
        record["CAN_DataFrame.DataBytes"][:len(msg.data)] = np.frombuffer(bytes(msg.data), dtype=np.uint8)
        self._times[self._count] = msg.timestamp - self._start_time
        self._count += 1
        if self._count == self.BATCH:
            self._flush()

    def _flush(self) -> None:
        if self._count:
            self._mdf.extend(0, [(self._times[:self._count].copy(), None), (self._records[:self._count].copy(), None)])
            self._records[:] = 0
            self._count = 0

    def stop(self) -> None:
        self._flush()
        super().stop()
