"""What the project's command lines share: one-line usage errors and a checked number of seconds."""

from __future__ import annotations

import argparse
import math
import zipfile
from pathlib import Path


class CommandLine(argparse.ArgumentParser):
    """argparse with one-line errors: `<prog>: error: <what is wrong> (see <prog> --help)`, exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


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
