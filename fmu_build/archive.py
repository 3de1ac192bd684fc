"""One FMU: pythonfmu's archive, completed for hosts that are not Python, then validated.

pythonfmu builds the archive (the slave script, its packages, the model description);
`repackage` completes the model description (`model_description`), adds `documentation/` and
puts the project's own binaries (`native_guard`: the guard and the Python slave) in place of
pythonfmu's. Only linux64 is built: the binaries are compiled here, for this platform. `needsExecutionTool` is false: the model is inside the FMU; the Python runtime it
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
from .native_guard import SLAVE_BINARY, compile_guard, compile_slave
from .recipes import SHARED_MODULES, FmuRecipe

def repackage(fmu: Path, recipe: FmuRecipe, guard: Path, slave: Path) -> None:
    """Complete the model description; the guard and the Python slave in place of pythonfmu's binaries."""
    own_binary = f"binaries/{PLATFORM}/{recipe.model_identifier}.so"
    with tempfile.TemporaryDirectory() as tmp:
        rewritten = Path(tmp) / fmu.name
        with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(rewritten, "w", zipfile.ZIP_DEFLATED) as target:
            names = source.namelist()
            if own_binary not in names:
                raise BuildError(f"pythonfmu wrote no {own_binary} in {fmu.name} (found {names})")
            for item in source.infolist():
                name = item.filename
                if name.startswith("binaries/"):
                    continue  # pythonfmu's: replaced by the project's for this platform
                data = source.read(name)
                if name == "modelDescription.xml":
                    data = complete_model_description(data, recipe)
                target.writestr(name, data)
            target.write(guard, own_binary)
            target.write(slave, f"binaries/{PLATFORM}/{SLAVE_BINARY}")
        shutil.move(rewritten, fmu)


def validate(fmu: Path) -> None:
    from fmpy.validation import validate_fmu
    problems = validate_fmu(str(fmu))
    if problems:
        raise BuildError(f"{fmu.name} failed FMPy validation:\n  " + "\n  ".join(problems))


def build(recipe: FmuRecipe, dist: Path) -> Path:
    """Build one FMU: pythonfmu, then the completed model description, documentation and binaries."""
    from pythonfmu import FmuBuilder
    dist.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        documentation = write_documentation(recipe, Path(tmp) / "documentation")
        fmu = Path(FmuBuilder.build_FMU(recipe.script, dest=dist, project_files=[*recipe.packages, *SHARED_MODULES],
                                        documentation_folder=documentation, canGetAndSetFMUstate=True,
                                        canSerializeFMUstate=True, needsExecutionTool=False))
        with zipfile.ZipFile(fmu) as archive:  # pythonfmu's GUID, compiled into the guard
            guid = ElementTree.fromstring(archive.read("modelDescription.xml")).get("guid")
        repackage(fmu, recipe, compile_guard(Path(tmp) / f"{recipe.model_identifier}.so", guid=guid),
                  compile_slave(Path(tmp) / SLAVE_BINARY))
    validate(fmu)
    return fmu
