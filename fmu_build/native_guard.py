"""The FMUs' native binary: `fmu_src/native/fmi2_guard.c`, compiled for this Python.

The guard is the FMU's `<modelIdentifier>.so`, in front of pythonfmu's binary (kept as
`pythonfmu-export.so`): it loads libpython, starts the interpreter without aborting the host,
turns an error logged during a call into fmi2Error and keeps the error state, logs warnings
and errors even with loggingOn = false, and accepts `file:/` URIs.
"""

from __future__ import annotations

import shutil
import subprocess
import sysconfig
from pathlib import Path

from . import FMU_SRC, BuildError
from .documentation import python_soname

GUARD_SOURCE = FMU_SRC / "native" / "fmi2_guard.c"


def compile_guard(output: Path, soname: str | None = None, libdir: str | None = None,
                  guid: str | None = None) -> Path:
    """Compile fmu_src/native/fmi2_guard.c for this Python into `output` (a .so).

    `soname` and `libdir` (default: this Python's) say where the guard looks for libpython;
    `guid`, the FMU's, is compiled in so that fmi2Instantiate checks it even where the host did
    not extract modelDescription.xml (without it, the guard reads it from that file).
    """
    import fmpy
    compiler = shutil.which(sysconfig.get_config_var("CC").split()[0] if sysconfig.get_config_var("CC") else "cc") \
        or shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise BuildError("no C compiler found (cc or gcc): the FMU's native guard must be compiled; "
                         "install gcc (Debian: apt-get install gcc)")
    include = Path(sysconfig.get_paths()["include"])
    if not (include / "Python.h").exists():
        raise BuildError(f"Python.h not found in {include}: install this Python's headers (Debian: python3-dev)")
    soname = soname or python_soname()
    libdir = libdir if libdir is not None else sysconfig.get_config_var("LIBDIR") or ""
    command = [compiler, "-shared", "-fPIC", "-O2", "-Wall", "-Wextra", "-Wno-unused-parameter", "-Werror",
               f"-I{include}", f"-I{Path(fmpy.__file__).parent / 'c-code'}",
               f'-DPYTHON_SONAME="{soname}"', f'-DPYTHON_LIBDIR="{libdir}"',
               *([f'-DMODEL_GUID="{guid}"'] if guid else []),
               str(GUARD_SOURCE), "-o", str(output), "-pthread", "-ldl"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"compiling {GUARD_SOURCE.name} failed:\n{' '.join(command)}\n{result.stderr}")
    return output
