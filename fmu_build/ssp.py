"""`TruckWithEstimator.ssp`: the plant and the estimator as one SSP 1.0 system.

The archive holds `SystemStructure.ssd` and both FMUs under `resources/`. The system has two
components, `plant` (TruckPlant.fmu) and `estimator` (ContactForceEstimator.fmu); each of
the 16 estimator inputs (docs/method.md section 6.1) is connected from the plant output of the
same name. One parameter set, `paper`, binds the parameters of the paper's set-up (section
7.1): the plant in its prescribed_forces mode with the paper's truck and ideal sensors, the
estimator with the same truck's parameters and the observer preset `paper` (the paper's
gains). Values come from the variable tables, the vehicle sets and the preset file.

Any SSP 1.0 host runs it (the project's `truck-fmu-host` runs it in `ecos`); the step size is
the host's: the paper's figures are for 1 ms.
"""

from __future__ import annotations

import math
import zipfile
from pathlib import Path
from xml.etree import ElementTree

from truck_contact_forces.interface import estimator_variables
from truck_contact_forces.settings import PAPER_PRESET, observer_preset
from truck_contract.codes import PlantMode, SensorProfile
from truck_contract.signals import INPUT_NAMES
from truck_contract.vehicle import load_vehicle_parameters
from truck_plant.interface import plant_variables
from truck_plant.prescribed_forces import PaperScenario

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SYSTEM_NAME = "TruckWithEstimator"
NATIVE_SYSTEM_NAME = "TruckWithNativeEstimator"  # the same system with ContactForceEstimatorNative.fmu
PARAMETER_SET = PAPER_PRESET  # the parameter set of the paper's set-up, named after its observer preset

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
    vehicle = PaperScenario().vehicle
    estimator = {v.name: v.start for v in estimator_variables(load_vehicle_parameters(vehicle))
                 if v.causality == "parameter"}
    for name, value in observer_preset(PAPER_PRESET)["parameters"].items():
        estimator[name] = type(estimator[name])(value)
    plant = {"vehicle": vehicle, "mode": int(PlantMode.PRESCRIBED_FORCES), "sensor_profile": int(SensorProfile.IDEAL)}
    return plant, estimator


def system_structure(name: str = SYSTEM_NAME, estimator_file: str = "ContactForceEstimator.fmu") -> bytes:
    """SystemStructure.ssd of the system `name`, whose estimator is resources/`estimator_file`."""
    root = ElementTree.Element(_tag(SSD, "SystemStructureDescription"), version="1.0", name=name,
                               generationTool="truck-contact-forces build_fmu.py")
    system = ElementTree.SubElement(root, _tag(SSD, "System"), name=name,
                                    description=f"TruckPlant feeding {estimator_file}, connected by name")
    elements = ElementTree.SubElement(system, _tag(SSD, "Elements"))
    plant_values, estimator_values = paper_parameter_values()
    _component(elements, "plant", "resources/TruckPlant.fmu", plant_variables(), plant_values)
    _component(elements, "estimator", f"resources/{estimator_file}", estimator_variables(), estimator_values)
    connections = ElementTree.SubElement(system, _tag(SSD, "Connections"))
    for name in INPUT_NAMES:
        ElementTree.SubElement(connections, _tag(SSD, "Connection"), startElement="plant", startConnector=name,
                               endElement="estimator", endConnector=name)
    ElementTree.SubElement(root, _tag(SSD, "DefaultExperiment"), startTime="0.0",
                           stopTime=repr(PaperScenario().duration))
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True)


def write_ssp(path: Path, plant_fmu: Path, estimator_fmu: Path) -> Path:
    """Write the .ssp archive named after its system (`path`'s stem; SSP 1.0 section 7:
    SystemStructure.ssd at the root), then validate its SystemStructure.ssd against the SSP 1.0
    schema (FMPy's copy of it). The estimator is the Python or the native FMU: both have the
    same variables."""
    from fmpy.ssp.ssd import read_ssd
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("SystemStructure.ssd", system_structure(path.stem, estimator_fmu.name))
        archive.write(plant_fmu, "resources/TruckPlant.fmu")
        archive.write(estimator_fmu, f"resources/{estimator_fmu.name}")
    read_ssd(str(path), validate=True)  # raises with the schema's messages
    return path
