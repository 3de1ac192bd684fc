"""What the project's command lines share: the exit statuses, one-line usage errors and a checked number
of seconds."""

from __future__ import annotations

import argparse
import math
import zipfile
from pathlib import Path


# The exit status of every command, one meaning each
DONE = 0      # done: every output written, nothing to flag
FLAGGED = 1   # done, every output written, but something is flagged: gaps or damage in a log, a floor missed,
              # runs of a campaign that failed
REFUSED = 2   # a usage or input error, nothing written: bad arguments, a file not found or not of its kind (a
              # log, a DBC, an FMU), a DBC without a needed message
FAILED = 3    # a run that failed part-way: an FMU's error, a bug
EXIT_STATUSES = (f"Exit status: {DONE} done; {FLAGGED} done but gaps, damage or missed floors flagged (all outputs "
                 f"written); {REFUSED} usage or input error (nothing written); {FAILED} a run failed part-way (the "
                 "message says why).")


class CommandLine(argparse.ArgumentParser):
    """argparse with one-line errors: `<prog>: error: <what is wrong> (see <prog> --help)`, exit status 2."""

    def error(self, message: str):
        self.exit(REFUSED, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def seconds(text: str) -> float:
    """A finite number of seconds, or an argparse error naming the text."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number of seconds") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text} s is not a finite time")
    return value


def holds(path: Path, member: str) -> bool:
    """True if `path` is a zip archive (an .fmu, an .ssp) with the file `member` in it."""
    try:
        with zipfile.ZipFile(path) as archive:
            archive.getinfo(member)
    except (zipfile.BadZipFile, KeyError, OSError):
        return False
    return True
