"""`TruckWithEstimator.ssp`: the plant and the estimator as one SSP 1.0 system.

The archive holds `SystemStructure.ssd` and both FMUs under `resources/`. The system has two
components, `plant` (TruckPlant.fmu) and `estimator` (ContactForceEstimator.fmu); each of
the 16 estimator inputs of SPEC 6.1 is connected from the plant output of the same name. One
parameter set, `paper`, binds the parameters of the paper's set-up (SPEC 7): the plant in its
prescribed_forces mode with the paper's truck and ideal sensors, the estimator with the same
truck's parameters and the `super_twisting` configuration of
`scenarios/paper_constant_steer.toml` (the paper's gains, the one with floors). Values come
from the variable tables, the parameter-set files and that configuration file.

Any SSP 1.0 host runs it (the project's `truck-fmu-host` runs it in `ecos`); the step size is
the host's: the paper's figures are for 1 ms.
"""

from __future__ import annotations

import math
import zipfile
from pathlib import Path
from xml.etree import ElementTree

from truck_contact_forces.interface import estimator_variables
from truck_contact_forces.parameters import load_vehicle_parameters
from truck_contact_forces.signals import INPUT_NAMES
from truck_plant.interface import plant_variables
from truck_plant.prescribed_forces import PaperScenario

from .paper_validation import load_configuration

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SYSTEM_NAME = "TruckWithEstimator"
PARAMETER_SET = "paper"
PAPER_OBSERVER = "super_twisting"  # of scenarios/paper_constant_steer.toml
PLANT_PRESCRIBED_FORCES, SENSORS_IDEAL = 2, 1

ElementTree.register_namespace("ssd", SSD)
ElementTree.register_namespace("ssc", SSC)
ElementTree.register_namespace("ssv", SSV)


def _tag(namespace: str, name: str) -> str:
    return f"{{{namespace}}}{name}"


def _value_text(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"SSP parameter value {value} is not finite")
        return repr(value)
    return str(value)


def _component(parent, name: str, source: str, variables, values: dict) -> None:
    component = ElementTree.SubElement(parent, _tag(SSD, "Component"), name=name, source=source,
                                       type="application/x-fmu-sharedlibrary")
    connectors = ElementTree.SubElement(component, _tag(SSD, "Connectors"))
    for var in variables:
        if var.causality in ("input", "output") and var.name in INPUT_NAMES:
            connector = ElementTree.SubElement(connectors, _tag(SSD, "Connector"), name=var.name,
                                               kind=var.causality)
            ElementTree.SubElement(connector, _tag(SSC, var.type))
    bindings = ElementTree.SubElement(component, _tag(SSD, "ParameterBindings"))
    binding = ElementTree.SubElement(bindings, _tag(SSD, "ParameterBinding"))
    holder = ElementTree.SubElement(binding, _tag(SSD, "ParameterValues"))
    parameter_set = ElementTree.SubElement(holder, _tag(SSV, "ParameterSet"), version="1.0", name=PARAMETER_SET)
    parameters = ElementTree.SubElement(parameter_set, _tag(SSV, "Parameters"))
    kind_of = {var.name: var.type for var in variables}
    for name, value in values.items():
        parameter = ElementTree.SubElement(parameters, _tag(SSV, "Parameter"), name=name)
        ElementTree.SubElement(parameter, _tag(SSV, kind_of[name]), value=_value_text(value))


def paper_parameter_values() -> tuple[dict, dict]:
    """(plant values, estimator values) of the `paper` parameter set, FMU-typed."""
    config = load_configuration()
    estimator = {v.name: v.start for v in estimator_variables(load_vehicle_parameters(config["vehicle"]))
                 if v.causality == "parameter"}
    for name, value in config["observers"][PAPER_OBSERVER]["parameters"].items():
        estimator[name] = type(estimator[name])(value)
    plant = {"vehicle": config["vehicle"], "mode": PLANT_PRESCRIBED_FORCES, "sensor_profile": SENSORS_IDEAL}
    return plant, estimator


def system_structure() -> bytes:
    """SystemStructure.ssd of the system."""
    root = ElementTree.Element(_tag(SSD, "SystemStructureDescription"), version="1.0", name=SYSTEM_NAME,
                               generationTool="truck-contact-forces build_fmu.py")
    system = ElementTree.SubElement(root, _tag(SSD, "System"), name=SYSTEM_NAME,
                                    description="TruckPlant feeding the ContactForceEstimator, connected by name")
    elements = ElementTree.SubElement(system, _tag(SSD, "Elements"))
    plant_values, estimator_values = paper_parameter_values()
    _component(elements, "plant", "resources/TruckPlant.fmu", plant_variables(), plant_values)
    _component(elements, "estimator", "resources/ContactForceEstimator.fmu", estimator_variables(),
               estimator_values)
    connections = ElementTree.SubElement(system, _tag(SSD, "Connections"))
    for name in INPUT_NAMES:
        ElementTree.SubElement(connections, _tag(SSD, "Connection"), startElement="plant", startConnector=name,
                               endElement="estimator", endConnector=name)
    ElementTree.SubElement(root, _tag(SSD, "DefaultExperiment"), startTime="0.0",
                           stopTime=repr(PaperScenario().duration))
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True)


def write_ssp(path: Path, plant_fmu: Path, estimator_fmu: Path) -> Path:
    """Write the .ssp archive (SSP 1.0 section 7: SystemStructure.ssd at the root), then
    validate its SystemStructure.ssd against the SSP 1.0 schema (FMPy's copy of it)."""
    from fmpy.ssp.ssd import read_ssd
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("SystemStructure.ssd", system_structure())
        archive.write(plant_fmu, "resources/TruckPlant.fmu")
        archive.write(estimator_fmu, "resources/ContactForceEstimator.fmu")
    read_ssd(str(path), validate=True)  # raises with the schema's messages
    return path
