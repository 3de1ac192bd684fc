"""Build the project's FMUs into dist/ and check them (`python build_fmu.py`).

- `dist/ContactForceEstimator.fmu`: the estimator (SPEC 6.1), from
  `fmu_src/contact_force_estimator_fmu.py` and the core package `fmu_src/truck_contact_forces`.
- `dist/TruckPlant.fmu`: the reference plant (SPEC 6.2), from `fmu_src/truck_plant_fmu.py` and
  the packages `truck_plant` and `truck_contact_forces` (whose signal table and vehicle sets
  it shares).
- `dist/TruckWithEstimator.ssp`: both FMUs connected (SSP 1.0), see `harness/ssp.py`;
- `dist/cross-check/fmus/2.0/cs/linux64/truck-contact-forces/<version>/<Model>/`: the
  fmi-cross-check folders of both FMUs, see `harness/cross_check.py`.

pythonfmu builds each archive; this script then completes it for hosts that are not Python:

- the model description gets `UnitDefinitions` with display units (deg, deg/s, rpm, km/h, kN),
  `unit`/`displayUnit` on every Real, output `dependencies` and `InitialUnknowns`, all from
  the variable tables (`truck_contact_forces.interface`, `truck_plant.interface`);
- `documentation/` gets an index page and `externalDependencies.txt` (which Python and which
  packages the host needs), generated from the same tables and the build environment;
- the binary: pythonfmu's library is kept as `binaries/linux64/pythonfmu-export.so` and the
  FMU's own `<modelIdentifier>.so` is the native guard compiled from
  `fmu_src/native/fmi2_guard.c` (libpython loading, fmi2Error instead of fmi2Fatal, logging,
  `file:/` URIs). Only linux64 is built: the guard is compiled here, for this platform.

`needsExecutionTool` is false: the model is inside the FMU; the Python runtime it needs is an
external dependency, stated in `externalDependencies.txt` (hosts such as PyFMI refuse FMUs
that need an execution tool). Then FMPy's `validate_fmu` checks each FMU; any problem fails
the build.
"""

from __future__ import annotations

import argparse
import html
import importlib.metadata
import platform
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

HERE = Path(__file__).resolve().parent
FMU_SRC = HERE / "fmu_src"
DIST = HERE / "dist"
sys.path.insert(0, str(FMU_SRC))

from truck_contact_forces import __version__  # noqa: E402
from truck_contact_forces.interface import DISPLAY_UNITS, UNITS, display_unit, estimator_variables  # noqa: E402
from truck_plant.interface import plant_variables  # noqa: E402

SLAVE_BASE = FMU_SRC / "fmu_slave_base.py"
GUARD_SOURCE = FMU_SRC / "native" / "fmi2_guard.c"
INNER_BINARY = "pythonfmu-export.so"
PLATFORM = "linux64"


class BuildError(RuntimeError):
    """The FMU could not be built or failed validation."""


@dataclass(frozen=True)
class FmuRecipe:
    """What goes into one FMU."""

    model_identifier: str
    script: Path
    packages: tuple[Path, ...]
    variables: tuple
    requirements: tuple[str, ...]   # Python distributions the FMU's code imports
    direct_feedthrough: bool        # outputs depend on the inputs set at the same communication point
    summary: str


ESTIMATOR = FmuRecipe(
    "ContactForceEstimator", FMU_SRC / "contact_force_estimator_fmu.py", (FMU_SRC / "truck_contact_forces",),
    estimator_variables(), ("numpy",), True,
    "Virtual sensor: the eight tyre contact forces of a two-axle truck from CAN-bus signals, air-spring "
    "forces and axle accelerometers (sliding-mode unknown-input observers). Outputs are the estimates for "
    "the inputs set at the same communication point (direct feedthrough).")
PLANT = FmuRecipe(
    "TruckPlant", FMU_SRC / "truck_plant_fmu.py", (FMU_SRC / "truck_plant", FMU_SRC / "truck_contact_forces"),
    plant_variables(), ("numpy", "pandas"), False,
    "Reference two-axle truck for validating the estimator: planar, wheel, body and axle dynamics with "
    "Magic Formula tyres, ISO 8608 roads and CAN-like sensors. Outputs after fmi2DoStep(t, h) are those at "
    "t + h; they do not depend on inputs set at the same point.")


# -- modelDescription.xml ---------------------------------------------------------------------

def complete_model_description(model_description: bytes, recipe: FmuRecipe) -> bytes:
    """Add units, display units, output dependencies and InitialUnknowns (FMI 2.0 2.2.2, 2.2.8)."""
    root = ElementTree.fromstring(model_description)
    root.set("generationTool", f"truck-contact-forces {__version__} build_fmu.py ({root.get('generationTool')})")
    by_name = {v.name: v for v in recipe.variables}
    used = sorted({v.unit for v in recipe.variables if v.unit})
    unknown = [u for u in used if u not in UNITS]
    if unknown:
        raise BuildError(f"units without definition in interface.UNITS: {unknown}")
    definitions = ElementTree.Element("UnitDefinitions")
    for name in used:
        unit = ElementTree.SubElement(definitions, "Unit", name=name)
        ElementTree.SubElement(unit, "BaseUnit", {k: str(v) for k, v in UNITS[name].items()})
        for shown, (of_unit, factor) in DISPLAY_UNITS.items():
            if of_unit == name:
                ElementTree.SubElement(unit, "DisplayUnit", name=shown, factor=repr(factor))
    # Schema order: CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories, ...
    root.insert([child.tag for child in root].index("CoSimulation") + 1, definitions)
    input_indices = []
    for index, scalar in enumerate(root.iter("ScalarVariable"), start=1):
        var = by_name[scalar.get("name")]
        real = scalar.find("Real")
        if real is not None and var.unit:
            real.set("unit", var.unit)
            if display_unit(var.name, var.unit):
                real.set("displayUnit", display_unit(var.name, var.unit))
        if var.causality == "input":
            input_indices.append(str(index))
    structure = root.find("ModelStructure")
    outputs = structure.find("Outputs")
    # Estimator: every output depends on every input (a non-finite input holds all forces,
    # signals.Status). Plant: outputs come from the state only (no direct feedthrough).
    dependencies = " ".join(input_indices) if recipe.direct_feedthrough else ""
    for unknown_output in outputs:
        unknown_output.set("dependencies", dependencies)
    initial = ElementTree.Element("InitialUnknowns")
    for unknown_output in outputs:  # no dependencies attribute: may depend on every parameter and input
        ElementTree.SubElement(initial, "Unknown", index=unknown_output.get("index"))
    structure.insert(list(structure).index(outputs) + 1, initial)
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True)


# -- documentation/ ---------------------------------------------------------------------------

def python_requirements(recipe: FmuRecipe) -> list[str]:
    """`name==version` of each distribution the FMU imports, as installed in this build."""
    return [f"{name}=={importlib.metadata.version(name)}" for name in recipe.requirements]


def python_soname() -> str:
    """The soname of this Python's shared library (what the guard loads)."""
    return sysconfig.get_config_var("INSTSONAME") or f"libpython{sys.version_info.major}.{sys.version_info.minor}.so"


def external_dependencies(recipe: FmuRecipe) -> str:
    """documentation/externalDependencies.txt (FMI 2.0 section 2.4)."""
    soname = python_soname()
    major_minor = f"{sys.version_info.major}.{sys.version_info.minor}"
    packages = "\n".join(f"   - {line}" for line in python_requirements(recipe))
    return f"""{recipe.model_identifier} {__version__}: FMI 2.0 Co-Simulation, platform {PLATFORM} only.

The FMU runs Python code inside the host process (pythonfmu {importlib.metadata.version("pythonfmu")}).
The host needs:

1. CPython {major_minor} (this FMU was built with {platform.python_version()}) as a shared library,
   {soname}. Python hosts (FMPy) already have it. Other hosts: the FMU's binary
   loads it by name, then from {sysconfig.get_config_var("LIBDIR")} (where it was on the
   build machine); otherwise put its folder on LD_LIBRARY_PATH, or start the host with
   LD_PRELOAD=/path/to/{soname}.
2. The standard library of that Python: if it is not where the library was built to look,
   PYTHONHOME=<prefix> (python{major_minor} -c "import sys; print(sys.base_prefix)").
3. These packages, importable by that Python (its site-packages, or PYTHONPATH):
{packages}
   (the versions this FMU was built and tested with).

The project's command `truck-fmu-host env` prints LD_PRELOAD, PYTHONHOME and PYTHONPATH
found from a Python environment, and `truck-fmu-host simulate` runs an FMU or an SSP file
in the native host ecos with them.

When something is missing, fmi2Instantiate returns NULL and the FMI log says what to set.
Known limits: Windows and macOS binaries are not included; Simulink needs its out-of-process
FMU execution; see documentation/index.html.
"""


def documentation_page(recipe: FmuRecipe) -> str:
    """documentation/index.html: what the FMU does, its variables and what the host needs."""
    rows = []
    for var in recipe.variables:
        shown = display_unit(var.name, var.unit) if var.unit else ""
        start = "" if var.start is None else html.escape(str(var.start))
        rows.append(f"<tr><td><code>{html.escape(var.name)}</code></td><td>{var.causality}</td><td>{var.type}</td>"
                    f"<td>{html.escape(var.unit)}</td><td>{shown}</td><td>{start}</td>"
                    f"<td>{html.escape(var.description)}</td></tr>")
    table = "\n".join(rows)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{recipe.model_identifier}</title></head>
<body>
<h1>{recipe.model_identifier} {__version__}</h1>
<p>{html.escape(recipe.summary)}</p>
<h2>Running it</h2>
<p>FMI 2.0 Co-Simulation, linux64. The FMU runs Python inside the host: read
<a href="externalDependencies.txt">externalDependencies.txt</a> first. A Python exception inside
the FMU is returned as fmi2Error with the message in the FMI log; the instance then accepts only
getters, fmi2Reset, fmi2Terminate and fmi2FreeInstance. A bad parameter makes
fmi2ExitInitializationMode return fmi2Error, naming the parameter. Warnings and errors are
logged even with loggingOn = false. fmi2GetFMUstate / fmi2SetFMUstate and their serialisation
save the complete internal state.</p>
<h2>Variables</h2>
<p>Units are SI; the display unit is what hosts show by default.</p>
<table border="1" cellspacing="0" cellpadding="3">
<tr><th>name</th><th>causality</th><th>type</th><th>unit</th><th>display unit</th><th>start</th><th>description</th></tr>
{table}
</table>
</body></html>
"""


def write_documentation(recipe: FmuRecipe, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "index.html").write_text(documentation_page(recipe), encoding="utf-8")
    (folder / "externalDependencies.txt").write_text(external_dependencies(recipe), encoding="utf-8")
    return folder


# -- the native guard -------------------------------------------------------------------------

def compile_guard(output: Path, soname: str | None = None, libdir: str | None = None) -> Path:
    """Compile fmu_src/native/fmi2_guard.c for this Python into `output` (a .so).

    `soname` and `libdir` (default: this Python's) say where the guard looks for libpython.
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
               str(GUARD_SOURCE), "-o", str(output), "-pthread", "-ldl"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"compiling {GUARD_SOURCE.name} failed:\n{' '.join(command)}\n{result.stderr}")
    return output


def repackage(fmu: Path, recipe: FmuRecipe, guard: Path) -> None:
    """Complete the model description and put the guard in front of pythonfmu's binary."""
    own_binary = f"binaries/{PLATFORM}/{recipe.model_identifier}.so"
    with tempfile.TemporaryDirectory() as tmp:
        rewritten = Path(tmp) / fmu.name
        with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(rewritten, "w", zipfile.ZIP_DEFLATED) as target:
            names = source.namelist()
            if own_binary not in names:
                raise BuildError(f"pythonfmu wrote no {own_binary} in {fmu.name} (found {names})")
            for item in source.infolist():
                name = item.filename
                if name.startswith("binaries/") and not name.startswith(f"binaries/{PLATFORM}/"):
                    continue  # other platforms would lack the guard
                data = source.read(name)
                if name == "modelDescription.xml":
                    data = complete_model_description(data, recipe)
                elif name == own_binary:
                    name = f"binaries/{PLATFORM}/{INNER_BINARY}"
                target.writestr(name, data)
            target.write(guard, own_binary)
        shutil.move(rewritten, fmu)


def validate(fmu: Path) -> None:
    from fmpy.validation import validate_fmu
    problems = validate_fmu(str(fmu))
    if problems:
        raise BuildError(f"{fmu.name} failed FMPy validation:\n  " + "\n  ".join(problems))


def build(recipe: FmuRecipe, dist: Path = DIST) -> Path:
    """Build one FMU: pythonfmu, then the completed model description, documentation and guard."""
    from pythonfmu import FmuBuilder
    dist.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        documentation = write_documentation(recipe, Path(tmp) / "documentation")
        fmu = Path(FmuBuilder.build_FMU(recipe.script, dest=dist, project_files=[*recipe.packages, SLAVE_BASE],
                                        documentation_folder=documentation, canGetAndSetFMUstate=True,
                                        canSerializeFMUstate=True, needsExecutionTool=False))
        repackage(fmu, recipe, compile_guard(Path(tmp) / f"{recipe.model_identifier}.so"))
    validate(fmu)
    return fmu


def build_estimator(dist: Path = DIST) -> Path:
    """dist/ContactForceEstimator.fmu."""
    return build(ESTIMATOR, dist)


def build_plant(dist: Path = DIST) -> Path:
    """dist/TruckPlant.fmu."""
    return build(PLANT, dist)


def build_system(dist: Path = DIST) -> Path:
    """Both FMUs, dist/TruckWithEstimator.ssp (harness/ssp.py) and dist/cross-check/
    (harness/cross_check.py); returns the .ssp."""
    sys.path.insert(0, str(HERE))
    from harness.cross_check import write_cross_check
    from harness.ssp import SYSTEM_NAME, write_ssp
    estimator, plant = build_estimator(dist), build_plant(dist)
    for fmu in (estimator, plant):
        print(f"built and validated {fmu}")
    for folder in write_cross_check(dist / "cross-check", estimator, plant):
        print(f"wrote {folder}")
    return write_ssp(dist / f"{SYSTEM_NAME}.ssp", plant, estimator)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dist", type=Path, default=DIST, help="output folder (default: dist/)")
    args = parser.parse_args(argv)
    try:
        print(f"wrote {build_system(args.dist)}")
    except BuildError as exc:
        print(f"build failed: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
