"""The Python FMUs' native binaries, compiled for this Python (linux64).

- `fmu_src/native/fmi2_guard.c`, the FMU's `<modelIdentifier>.so`: it links no Python; it loads
  libpython, starts the interpreter without aborting the host, checks every call against the
  FMI 2.0 state machine, turns an error logged during a call into fmi2Error and keeps the error
  state, logs warnings and errors even with loggingOn = false, and accepts `file:/` URIs;
- `fmu_src/native/python_slave.c`, `python_slave.so` beside it: runs the slave script's pythonfmu
  `Fmi2Slave` class through Python's C API (in place of pythonfmu's C++ binary).
"""

from __future__ import annotations

import shutil
import subprocess
import sysconfig
from pathlib import Path

from . import FMU_SRC, BuildError
from .documentation import python_soname

GUARD_SOURCE = FMU_SRC / "native" / "fmi2_guard.c"
SLAVE_SOURCE = FMU_SRC / "native" / "python_slave.c"
SLAVE_BINARY = "python_slave.so"  # the name fmi2_guard.c loads (INNER_LIBRARY)


def _compiler() -> str:
    configured = sysconfig.get_config_var("CC")
    compiler = shutil.which(configured.split()[0] if configured else "cc") or shutil.which("cc") \
        or shutil.which("gcc")
    if compiler is None:
        raise BuildError("no C compiler found (cc or gcc): the FMU's native binaries must be compiled; "
                         "install gcc (Debian: apt-get install gcc)")
    return compiler


def _compile(source: Path, output: Path, defines: list[str]) -> Path:
    """`source` as a shared library `output`, against this Python's headers and FMI 2.0's."""
    import fmpy
    include = Path(sysconfig.get_paths()["include"])
    if not (include / "Python.h").exists():
        raise BuildError(f"Python.h not found in {include}: install this Python's headers (Debian: python3-dev)")
    command = [_compiler(), "-shared", "-fPIC", "-O2", "-Wall", "-Wextra", "-Wno-unused-parameter", "-Werror",
               f"-I{include}", f"-I{Path(fmpy.__file__).parent / 'c-code'}", *defines,
               str(source), "-o", str(output), "-pthread", "-ldl"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"compiling {source.name} failed:\n{' '.join(command)}\n{result.stderr}")
    return output


def compile_guard(output: Path, soname: str | None = None, libdir: str | None = None,
                  guid: str | None = None) -> Path:
    """Compile fmu_src/native/fmi2_guard.c for this Python into `output` (a .so).

    `soname` and `libdir` (default: this Python's) say where the guard looks for libpython;
    `guid`, the FMU's, is compiled in so that fmi2Instantiate checks it even where the host did
    not extract modelDescription.xml (without it, the guard reads it from that file).
    """
    soname = soname or python_soname()
    libdir = libdir if libdir is not None else sysconfig.get_config_var("LIBDIR") or ""
    return _compile(GUARD_SOURCE, output, [f'-DPYTHON_SONAME="{soname}"', f'-DPYTHON_LIBDIR="{libdir}"',
                                           *([f'-DMODEL_GUID="{guid}"'] if guid else [])])


def compile_slave(output: Path) -> Path:
    """Compile fmu_src/native/python_slave.c for this Python into `output` (python_slave.so).

    No Python library is linked: the symbols resolve against the libpython that the guard
    loads (RTLD_GLOBAL) before it loads this library.
    """
    return _compile(SLAVE_SOURCE, output, [])
