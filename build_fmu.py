"""Build the project's FMUs into dist/ and check them (`python build_fmu.py`).

- `dist/ContactForceEstimator.fmu`: the estimator (SPEC 6.1), from
  `fmu_src/contact_force_estimator_fmu.py` and the core package `fmu_src/truck_contact_forces`.
- `dist/TruckPlant.fmu`: the reference plant (SPEC 6.2), from `fmu_src/truck_plant_fmu.py` and
  the packages `truck_plant` and `truck_contact_forces` (whose signal table and vehicle sets
  it shares).

pythonfmu writes no units, so the build adds `UnitDefinitions` and a `unit` attribute on every
Real from the variable table (`truck_contact_forces.interface`), then runs FMPy's
`validate_fmu`; any problem fails the build.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree

HERE = Path(__file__).resolve().parent
FMU_SRC = HERE / "fmu_src"
DIST = HERE / "dist"
sys.path.insert(0, str(FMU_SRC))

from truck_contact_forces.interface import UNITS, estimator_variables  # noqa: E402
from truck_plant.interface import plant_variables  # noqa: E402

ESTIMATOR_SCRIPT = FMU_SRC / "contact_force_estimator_fmu.py"
PLANT_SCRIPT = FMU_SRC / "truck_plant_fmu.py"
CORE_PACKAGE = FMU_SRC / "truck_contact_forces"
PLANT_PACKAGE = FMU_SRC / "truck_plant"


class BuildError(RuntimeError):
    """The FMU could not be built or failed validation."""


def add_units(model_description: bytes, variables) -> bytes:
    """Insert UnitDefinitions and `unit=` attributes (FMI 2.0 section 2.2.2) into the XML."""
    root = ElementTree.fromstring(model_description)
    unit_of = {v.name: v.unit for v in variables if v.unit}
    used = sorted(set(unit_of.values()))
    unknown = [u for u in used if u not in UNITS]
    if unknown:
        raise BuildError(f"units without definition in interface.UNITS: {unknown}")
    definitions = ElementTree.Element("UnitDefinitions")
    for name in used:
        unit = ElementTree.SubElement(definitions, "Unit", name=name)
        ElementTree.SubElement(unit, "BaseUnit", {k: str(v) for k, v in UNITS[name].items()})
    # Schema order: CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories, ...
    position = [child.tag for child in root].index("CoSimulation") + 1
    root.insert(position, definitions)
    for scalar in root.iter("ScalarVariable"):
        name = scalar.get("name")
        real = scalar.find("Real")
        if real is not None and name in unit_of:
            real.set("unit", unit_of[name])
    add_initial_unknowns(root)
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True)


def add_initial_unknowns(root: ElementTree.Element) -> None:
    """List every output in ModelStructure/InitialUnknowns (FMI 2.0 section 2.2.8).

    No `dependencies` attribute: each output depends on every input, since a non-finite
    value of any input holds all the forces (the bad-input policy of signals.Status).
    """
    structure = root.find("ModelStructure")
    outputs = structure.find("Outputs")
    if outputs is None or structure.find("InitialUnknowns") is not None:
        return
    initial = ElementTree.Element("InitialUnknowns")
    for unknown in outputs:
        ElementTree.SubElement(initial, "Unknown", index=unknown.get("index"))
    children = list(structure)
    structure.insert(children.index(outputs) + 1 + sum(c.tag == "Derivatives" for c in children), initial)


def rewrite_model_description(fmu: Path, transform) -> None:
    """Replace modelDescription.xml inside the FMU archive by transform(old bytes)."""
    with tempfile.TemporaryDirectory() as tmp:
        rewritten = Path(tmp) / fmu.name
        with zipfile.ZipFile(fmu) as source, zipfile.ZipFile(rewritten, "w", zipfile.ZIP_DEFLATED) as target:
            for item in source.infolist():
                data = source.read(item.filename)
                if item.filename == "modelDescription.xml":
                    data = transform(data)
                target.writestr(item.filename, data)
        shutil.move(rewritten, fmu)


def validate(fmu: Path) -> None:
    from fmpy.validation import validate_fmu
    problems = validate_fmu(str(fmu))
    if problems:
        raise BuildError(f"{fmu.name} failed FMPy validation:\n  " + "\n  ".join(problems))


def build(script: Path, packages: list[Path], variables, dist: Path) -> Path:
    """Build one FMU with pythonfmu, add units and InitialUnknowns, validate; return its path."""
    from pythonfmu import FmuBuilder
    dist.mkdir(parents=True, exist_ok=True)
    fmu = Path(FmuBuilder.build_FMU(script, dest=dist, project_files=packages))
    rewrite_model_description(fmu, lambda xml: add_units(xml, variables))
    validate(fmu)
    return fmu


def build_estimator(dist: Path = DIST) -> Path:
    """dist/ContactForceEstimator.fmu."""
    return build(ESTIMATOR_SCRIPT, [CORE_PACKAGE], estimator_variables(), dist)


def build_plant(dist: Path = DIST) -> Path:
    """dist/TruckPlant.fmu."""
    return build(PLANT_SCRIPT, [PLANT_PACKAGE, CORE_PACKAGE], plant_variables(), dist)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dist", type=Path, default=DIST, help="output folder (default: dist/)")
    args = parser.parse_args(argv)
    try:
        for fmu in (build_estimator(args.dist), build_plant(args.dist)):
            print(f"built and validated {fmu}")
    except BuildError as exc:
        print(f"build failed: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
