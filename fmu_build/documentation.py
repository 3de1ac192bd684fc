"""`documentation/` of each FMU: an index page of its variables and `externalDependencies.txt`.

Generated from the recipe's variable table and from the build environment (which Python and
which package versions the FMU was built with, FMI 2.0 section 2.4).
"""

from __future__ import annotations

import html
import importlib.metadata
import platform
import sys
import sysconfig
from pathlib import Path

from truck_contract import __version__

from .recipes import FmuRecipe

PLATFORM = "linux64"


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
        shown = var.display_unit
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
