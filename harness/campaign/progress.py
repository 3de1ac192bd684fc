"""The campaign's progress on stderr: runs resolved from the file (`Resolving`), then runs done,
failed, retried, and the estimated time left (`Progress`).

On a terminal the line is redrawn in place; otherwise (a log file, a test) one line is printed
per finished run. The time left is the mean wall time between finished runs of this invocation
times the runs still to do (runs skipped because an earlier invocation finished them do not count).
"""

from __future__ import annotations

import sys
import time

WIDTH = 24  # characters of the bar


def duration_text(seconds: float) -> str:
    """'1 h 02 min', '3 min 05 s', '42 s'."""
    seconds = max(0, int(round(seconds)))
    if seconds >= 3600:
        return f"{seconds // 3600} h {seconds % 3600 // 60:02d} min"
    if seconds >= 60:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds} s"


class Progress:
    """Counts of a campaign's runs, drawn on `stream`."""

    def __init__(self, total: int, skipped: int = 0, stream=None) -> None:
        self.total, self.skipped = total, skipped
        self.done = self.failed = self.retried = 0
        self.stream = stream or sys.stderr
        self.started = time.perf_counter()
        self.in_place = hasattr(self.stream, "isatty") and self.stream.isatty()
        if skipped:
            self._print(f"campaign: {skipped} of {total} runs already done, skipped")

    def _print(self, text: str) -> None:
        if self.in_place:
            self.stream.write("\r\033[K" + text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def line(self) -> str:
        finished = self.skipped + self.done + self.failed
        filled = int(WIDTH * finished / self.total) if self.total else WIDTH
        now = self.done + self.failed
        left = self.total - finished
        eta = duration_text((time.perf_counter() - self.started) / now * left) if now else "?"
        return (f"[{'#' * filled}{'.' * (WIDTH - filled)}] {finished}/{self.total} runs, {self.failed} failed, "
                f"{self.retried} retried, about {eta} left")

    def retry(self, run, message: str) -> None:
        self.retried += 1
        if not self.in_place:
            self._print(f"campaign: run {run.key} ({run.scenario}, {run.vehicle}, {run.variant}) failed, "
                        f"retrying: {message[:200]}")

    def finished(self, row: dict) -> None:
        if row["status"] == "ok":
            self.done += 1
        else:
            self.failed += 1
        self._print(self.line())

    def close(self) -> None:
        if self.in_place:
            self.stream.write("\n")
            self.stream.flush()


class Resolving:
    """The runs of a large campaign file resolved so far (`load_campaign` calls this with the count
    done and the count of all), shown once resolving has taken `after_s` and then every `every_s`.

    A file of 10^5 runs takes seconds to check and resolve before the first run starts."""

    def __init__(self, stream=None, after_s: float = 1.0, every_s: float = 1.0) -> None:
        self.stream = stream or sys.stderr
        self.after_s, self.every_s = after_s, every_s
        self.started = time.perf_counter()
        self.shown_at: float | None = None

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        due = now - self.started >= self.after_s and (self.shown_at is None or now - self.shown_at >= self.every_s)
        if due or (done == total and self.shown_at is not None):
            self.shown_at = now
            self.stream.write(f"campaign: resolving the runs of the file, {done} of {total}\n")
            self.stream.flush()
