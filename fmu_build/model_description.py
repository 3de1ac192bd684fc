"""Completes pythonfmu's `modelDescription.xml` from the variable table (FMI 2.0 sections 2.2.2, 2.2.7, 2.2.8).

pythonfmu's `Real` has no unit attribute, no variable has a min or max and it writes no output
dependencies: this adds `UnitDefinitions` with display units (deg, deg/s, rpm, km/h, kN),
`unit`/`displayUnit` on every Real, `min`/`max` on every bounded Real and Integer, output
`dependencies` and `InitialUnknowns`, all from the recipe's table. The native FMU's writer
(`native_fmu.model_description`) uses the same pieces.
"""

from __future__ import annotations

from xml.etree import ElementTree

from truck_contract import __version__
from truck_contract.fmi import DISPLAY_UNITS, UNITS, FmuVariable

from . import BuildError
from .recipes import FmuRecipe


def value_text(variable: FmuVariable, value) -> str:
    """`value` as the XML attribute of the variable's type writes it (exact for a Real)."""
    if variable.type == "Boolean":
        return "true" if value else "false"
    if variable.type == "Integer":
        return str(int(value))
    return repr(float(value))


def type_attributes(variable: FmuVariable) -> dict[str, str]:
    """unit, displayUnit, min and max of the variable's <Real> or <Integer> (FMI 2.0 section 2.2.7)."""
    attributes = {}
    if variable.type == "Real" and variable.unit:
        attributes["unit"] = variable.unit
        if variable.display_unit:
            attributes["displayUnit"] = variable.display_unit
    if variable.minimum is not None:
        attributes["min"] = value_text(variable, variable.minimum)
    if variable.maximum is not None:
        attributes["max"] = value_text(variable, variable.maximum)
    return attributes


def _unit_definitions(units: list[str]) -> ElementTree.Element:
    definitions = ElementTree.Element("UnitDefinitions")
    for name in units:
        unit = ElementTree.SubElement(definitions, "Unit", name=name)
        ElementTree.SubElement(unit, "BaseUnit", {k: str(v) for k, v in UNITS[name].items()})
        for shown, (of_unit, factor) in DISPLAY_UNITS.items():
            if of_unit == name:
                ElementTree.SubElement(unit, "DisplayUnit", name=shown, factor=repr(factor))
    return definitions


def _model_structure(root: ElementTree.Element, input_indices: list[str], direct_feedthrough: bool) -> None:
    """Output dependencies and InitialUnknowns. Estimator: every output depends on every input
    (a non-finite input holds all forces). Plant: outputs come from the state only."""
    structure = root.find("ModelStructure")
    outputs = structure.find("Outputs")
    dependencies = " ".join(input_indices) if direct_feedthrough else ""
    for unknown_output in outputs:
        unknown_output.set("dependencies", dependencies)
    initial = ElementTree.Element("InitialUnknowns")
    for unknown_output in outputs:  # no dependencies attribute: may depend on every parameter and input
        ElementTree.SubElement(initial, "Unknown", index=unknown_output.get("index"))
    structure.insert(list(structure).index(outputs) + 1, initial)


def complete_model_description(model_description: bytes, recipe: FmuRecipe) -> bytes:
    """pythonfmu's model description with units, display units, ranges, dependencies and InitialUnknowns."""
    root = ElementTree.fromstring(model_description)
    root.set("generationTool", f"truck-contact-forces {__version__} build_fmu.py ({root.get('generationTool')})")
    by_name = {v.name: v for v in recipe.variables}
    scalars = list(root.iter("ScalarVariable"))
    if [s.get("name") for s in scalars] != [v.name for v in recipe.variables]:
        raise BuildError(f"{recipe.model_identifier}: pythonfmu registered other variables than the table")
    used = sorted({v.unit for v in recipe.variables if v.unit})
    # Schema order: CoSimulation, UnitDefinitions, TypeDefinitions, LogCategories, ...
    root.insert([child.tag for child in root].index("CoSimulation") + 1, _unit_definitions(used))
    input_indices = []
    for index, scalar in enumerate(scalars, start=1):
        var = by_name[scalar.get("name")]
        for name, value in type_attributes(var).items():
            scalar.find(var.type).set(name, value)
        if var.causality == "input":
            input_indices.append(str(index))
    _model_structure(root, input_indices, recipe.direct_feedthrough)
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True)
