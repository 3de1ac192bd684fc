"""`truck-fmu-host`: run the project's FMUs, or the `.ssp`, in a native host (ecos).

The FMUs run Python inside the host process (documentation/externalDependencies.txt in each
FMU). A host that is not Python needs three things from the environment, which this command
finds from the Python environment it runs in, and checks, before it starts the host:

- LD_PRELOAD: this Python's shared library (`sysconfig` LIBDIR / INSTSONAME);
- PYTHONHOME: its prefix (`sys.base_prefix`), where the standard library is;
- PYTHONPATH: the folders the FMUs' packages (numpy, pandas) are imported from here, and
  this environment's site-packages (for their dependencies).

The Python must be the one the FMUs were built for (major.minor, read from the FMUs). ecos
comes with the `ecospy` package; it needs Debian's `libtbb12`.

    truck-fmu-host simulate dist/TruckWithEstimator.ssp --step-size 0.001 --stop-time 15
    truck-fmu-host env        # the three variables, as shell exports, for another host

`simulate` runs `ecos simulate` in --output-dir (its CSV goes there), shows the FMUs' own log
messages, and exits non-zero if ecos fails or an FMU logged an error (ecos itself would go on
and write a CSV of a model that never started).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import importlib.util
import os
import re
import shlex
import shutil
import stat
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

from .command_line import CommandLine, holds, seconds

DEPENDENCIES_FILE = "documentation/externalDependencies.txt"


class NativeHostError(RuntimeError):
    """The native host cannot be run; the message says what to install or set."""


# -- what the FMUs need -----------------------------------------------------------------------

def fmu_requirements(path: Path) -> list[tuple[str, str, str]]:
    """(FMU name, Python major.minor, [packages]) of each Python FMU: the FMU, or those in an .ssp.

    An FMU without documentation/externalDependencies.txt (the native estimator) needs no Python
    and is not listed."""
    path = Path(path)
    if not path.is_file():
        raise NativeHostError(f"{path}: no such file (build it with `python build_fmu.py`)")
    found = []

    def read_fmu(name: str, archive: zipfile.ZipFile) -> None:
        try:
            text = archive.read(DEPENDENCIES_FILE).decode("utf-8")
        except KeyError:  # a native FMU (ContactForceEstimatorNative): it needs nothing of Python
            return
        version = re.search(r"CPython (\d+\.\d+)", text)
        packages = re.findall(r"^\s+- ([A-Za-z0-9_.-]+)==(\S+)$", text, flags=re.MULTILINE)
        found.append((name, version.group(1) if version else "", packages))

    with zipfile.ZipFile(path) as archive:
        if path.suffix == ".ssp":
            for member in archive.namelist():
                if member.endswith(".fmu"):
                    with tempfile.TemporaryFile() as copy:
                        copy.write(archive.read(member))
                        copy.seek(0)
                        with zipfile.ZipFile(copy) as fmu:
                            read_fmu(member, fmu)
        else:
            read_fmu(path.name, archive)
    return found


def python_environment(requirements=()) -> dict[str, str]:
    """LD_PRELOAD, PYTHONHOME and PYTHONPATH for running the FMUs with this Python."""
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    for fmu, needed, _ in requirements:
        if needed and needed != version:
            raise NativeHostError(f"{fmu} was built for Python {needed}; this is Python {version} "
                                  f"({sys.executable}). Run truck-fmu-host from a Python {needed} environment.")
    soname = sysconfig.get_config_var("INSTSONAME") or f"libpython{version}.so.1.0"
    candidates = [Path(d) / n for d in (sysconfig.get_config_var("LIBDIR") or "", "/usr/lib/x86_64-linux-gnu",
                                          "/usr/lib", "/usr/local/lib") if d
                  for n in (soname, sysconfig.get_config_var("LDLIBRARY") or "")
                  if n and n.endswith((".so", ".so.1.0"))]
    library = next((c for c in candidates if c.is_file()), None)
    if library is None:
        raise NativeHostError(f"this Python ({sys.executable}) has no shared library {soname} (looked in "
                              f"{', '.join(sorted({str(c.parent) for c in candidates}))}). Use a Python built with "
                              f"--enable-shared, or on Debian install libpython{version}.")
    home = Path(sys.base_prefix)
    if not (home / sys.platlibdir / f"python{version}" / "os.py").is_file():
        raise NativeHostError(f"the standard library of Python {version} is not under {home}")
    folders = []
    for name in sorted({package for _, _, packages in requirements for package, _ in packages} | {"numpy"}):
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None:
            raise NativeHostError(f"the FMUs need the package {name}, which this Python ({sys.executable}) "
                                  f"cannot import: pip install {name}")
        folder = str(Path(spec.origin).resolve().parents[1])
        if folder not in folders:
            folders.append(folder)
    for key in ("purelib", "platlib"):  # where those packages' own dependencies are
        folder = str(Path(sysconfig.get_paths()[key]).resolve())
        if folder not in folders and Path(folder).is_dir():
            folders.append(folder)
    for fmu, _, packages in requirements:
        for name, built_with in packages:
            installed = importlib.metadata.version(name)
            if installed != built_with:
                print(f"truck-fmu-host: note: {fmu} was built with {name} {built_with}, this environment has "
                      f"{installed}", file=sys.stderr)
    existing = os.environ.get("PYTHONPATH")
    return {"LD_PRELOAD": str(library), "PYTHONHOME": str(home),
            "PYTHONPATH": os.pathsep.join(folders + ([existing] if existing else []))}


# -- ecos --------------------------------------------------------------------------------------

def ecos_executable() -> Path:
    """The `ecos` command line of the ecospy package, made executable, checked to start."""
    spec = importlib.util.find_spec("ecospy")
    if spec is None or spec.origin is None:
        raise NativeHostError("ecos not found: pip install ecospy (or pip install -e \".[test]\")")
    ecos = Path(spec.origin).parent / "binaries" / "ecos"
    if not ecos.is_file():
        raise NativeHostError(f"the ecospy package has no {ecos} (linux64 only)")
    if not os.access(ecos, os.X_OK):  # the wheel does not keep the executable bit
        try:
            ecos.chmod(ecos.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
        except OSError:
            copy = Path(tempfile.gettempdir()) / "truck-fmu-host" / "ecos"
            copy.parent.mkdir(exist_ok=True)
            shutil.copy2(ecos, copy)
            copy.chmod(0o755)
            ecos = copy
    done = subprocess.run([str(ecos), "--version"], capture_output=True, text=True)
    if done.returncode != 0:
        hint = " Install Debian's libtbb12 (apt-get install libtbb12)." if "libtbb" in done.stderr else ""
        raise NativeHostError(f"{ecos} does not start: {done.stderr.strip()}.{hint}")
    return ecos


_FMU_MESSAGE = re.compile(r"\] (fmi2\w+) (.*)$")


def simulate(path: Path, step_size: float, stop_time: float, output_dir: Path, parameter_set: str | None = None,
             verbose: bool = False, extra: list[str] = ()) -> int:
    """Run `ecos simulate`; return 0, or 1 if ecos failed or an FMU logged an error."""
    path = Path(path).resolve()
    requirements = fmu_requirements(path)
    environment = python_environment(requirements) if requirements else {}  # a native FMU alone needs none
    ecos = ecos_executable()
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    command = [str(ecos), "simulate", "--path", str(path), "--stepSize", repr(step_size), "--stopTime",
               repr(stop_time), "--logLevel", "debug", *extra]
    if parameter_set:
        command += ["--parameterSet", parameter_set]
    print("truck-fmu-host: " + " ".join(f"{k}={shlex.quote(v)}" for k, v in environment.items()) + " "
          + shlex.join(command), file=sys.stderr)
    done = subprocess.run(command, cwd=output_dir, env={**os.environ, **environment}, capture_output=True,
                          text=True)
    errors = 0
    for line in (done.stdout + done.stderr).splitlines():
        message = _FMU_MESSAGE.search(line)
        if message:  # the FMUs' own messages, at any ecos log level
            errors += message.group(1) in ("fmi2Error", "fmi2Fatal")
            print(f"FMU {message.group(1)[4:].lower()}: {message.group(2)}")
        elif verbose or not ("[debug]" in line or "% complete" in line):
            print(line)
    if done.returncode != 0 or errors:
        print(f"truck-fmu-host: failed (ecos exit code {done.returncode}, {errors} FMU error message(s))",
              file=sys.stderr)
        return 1
    return 0


def _positive_seconds(text: str) -> float:
    value = seconds(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"{text} s must be a finite time > 0 s")
    return value


def _model_file(text: str) -> Path:
    """An .fmu or .ssp archive (checked before ecos sees it)."""
    path = Path(text)
    member = "SystemStructure.ssd" if path.suffix == ".ssp" else "modelDescription.xml"
    if path.suffix not in (".fmu", ".ssp"):
        raise argparse.ArgumentTypeError(f"{path} is not an .fmu or .ssp file")
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{path}: no such file (build it with `python build_fmu.py`)")
    if not holds(path, member):
        raise argparse.ArgumentTypeError(f"{path} is not a valid {path.suffix} archive (no {member})")
    return path


def parameter_sets(path: Path) -> list[str]:
    """The names of the parameter sets an .ssp binds (none for an .fmu)."""
    if path.suffix != ".ssp":
        return []
    with zipfile.ZipFile(path) as archive:
        text = archive.read("SystemStructure.ssd").decode("utf-8")
    return sorted(set(re.findall(r'<ssv:ParameterSet[^>]*\bname="([^"]+)"', text)))


def main(argv=None) -> int:
    parser = CommandLine(prog="truck-fmu-host", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True, metavar="<command>")
    run = commands.add_parser("simulate", help="run an .fmu or .ssp in ecos",
                              description="Run an .fmu or .ssp in ecos with the Python environment its FMUs need.")
    run.add_argument("path", type=_model_file, help="the .fmu or .ssp file")
    run.add_argument("--step-size", type=_positive_seconds, default=1e-3, help="communication step [s] (default: 0.001)")
    run.add_argument("--stop-time", type=_positive_seconds, default=15.0, help="end time [s] (default: 15)")
    run.add_argument("--output-dir", type=Path, default=Path("."), help="where ecos writes its CSV (default: .)")
    run.add_argument("--parameter-set", default=None,
                     help="SSP parameter set (TruckWithEstimator.ssp: paper; default: none, the FMUs' defaults)")
    run.add_argument("--verbose", action="store_true", help="also show ecos's debug lines (default: off)")
    run.add_argument("--ecos-arg", action="append", default=[], metavar="ARG",
                     help="an argument passed on to ecos simulate (repeatable, e.g. --ecos-arg=--noParallel; "
                          "default: none)")
    env = commands.add_parser("env", help="print LD_PRELOAD, PYTHONHOME, PYTHONPATH as shell exports",
                              description="Print the environment a native host needs for the project's Python FMUs.")
    env.add_argument("path", type=_model_file, nargs="?", help="check against this .fmu or .ssp (default: none)")
    args = parser.parse_args(argv)
    if args.command == "simulate" and args.parameter_set is not None:
        known = parameter_sets(args.path)
        if args.parameter_set not in known:
            parser.error(f"argument --parameter-set: {args.parameter_set!r} is not a parameter set of "
                         f"{args.path.name} (it has {', '.join(known) or 'none'})")
    try:
        if args.command == "env":
            requirements = fmu_requirements(args.path) if args.path else ()
            for name, value in python_environment(requirements).items():
                print(f"export {name}={shlex.quote(value)}")
            return 0
        return simulate(args.path, args.step_size, args.stop_time, args.output_dir, args.parameter_set,
                        args.verbose, args.ecos_arg)
    except NativeHostError as exc:
        print(f"truck-fmu-host: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"truck-fmu-host: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
