"""One FMU: pythonfmu's archive, completed for hosts that are not Python, then validated.

pythonfmu builds the archive; `repackage` completes its model description
(`model_description`), adds `documentation/` and puts the native guard (`native_guard`) in
front of pythonfmu's binary. Only linux64 is built: the guard is compiled here, for this
platform. `needsExecutionTool` is false: the model is inside the FMU; the Python runtime it
needs is an external dependency, stated in `externalDependencies.txt` (hosts such as PyFMI
refuse FMUs that need an execution tool). FMPy's `validate_fmu` then checks the FMU; any
problem fails the build.
"""

from __future__ import annotations

import shutil
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree

from . import BuildError
from .documentation import PLATFORM, write_documentation
from .model_description import complete_model_description
from .native_guard import compile_guard
from .recipes import SHARED_MODULES, FmuRecipe

INNER_BINARY = "pythonfmu-export.so"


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


def build(recipe: FmuRecipe, dist: Path) -> Path:
    """Build one FMU: pythonfmu, then the completed model description, documentation and guard."""
    from pythonfmu import FmuBuilder
    dist.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        documentation = write_documentation(recipe, Path(tmp) / "documentation")
        fmu = Path(FmuBuilder.build_FMU(recipe.script, dest=dist, project_files=[*recipe.packages, *SHARED_MODULES],
                                        documentation_folder=documentation, canGetAndSetFMUstate=True,
                                        canSerializeFMUstate=True, needsExecutionTool=False))
        with zipfile.ZipFile(fmu) as archive:  # pythonfmu's GUID, compiled into the guard
            guid = ElementTree.fromstring(archive.read("modelDescription.xml")).get("guid")
        repackage(fmu, recipe, compile_guard(Path(tmp) / f"{recipe.model_identifier}.so", guid=guid))
    validate(fmu)
    return fmu
