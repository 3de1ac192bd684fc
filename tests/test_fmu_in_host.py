"""Both real FMUs as a host sees them (issue 4): model description, errors, reset, several
instances, FMU state, resource URIs. Everything goes through FMPy and the FMUs' native guard."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from harness.fmu_runner import FmuInstance, FmuRunError
from truck_contract.signals import ADAPTED, DERIVATIVES, FORCE_NAMES, FORCES, INPUT_NAMES
from truck_plant.interface import COMMAND_NAMES
from truck_plant.prescribed_forces import PaperScenario, generate

STEP = 0.01  # s


@pytest.fixture(scope="module")
def signals(mining_truck):
    return generate(PaperScenario(duration=2.5), STEP, mining_truck)


def start(fmu: FmuInstance, start_values: dict) -> None:
    fmu.call(fmu.slave.setupExperiment, None, 0.0, None)
    fmu.call(fmu.slave.enterInitializationMode)
    fmu.set_values(start_values)
    fmu.call(fmu.slave.exitInitializationMode)


def drive_estimator(fmu: FmuInstance, signals, k_from: int, k_to: int) -> np.ndarray:
    """Set inputs, read the forces, step, for samples k_from..k_to-1; the forces [N] per row."""
    inputs, forces = fmu.value_references(INPUT_NAMES), fmu.value_references(FORCE_NAMES)
    rows, time = signals[list(INPUT_NAMES)].to_numpy(), signals["time"].to_numpy()
    recorded = []
    for k in range(k_from, k_to):
        fmu.call(fmu.slave.setReal, inputs, rows[k].tolist())
        recorded.append(fmu.call(fmu.slave.getReal, forces))
        fmu.call(fmu.slave.doStep, float(time[k]), STEP)
    return np.array(recorded)


def drive_plant(fmu: FmuInstance, k_from: int, k_to: int) -> np.ndarray:
    """A steer-and-drive command, stepped for k_from..k_to-1; every Real output per step."""
    commands = fmu.value_references(COMMAND_NAMES)
    outputs = [v.valueReference for v in fmu.model_description.modelVariables
               if v.causality == "output" and v.type == "Real"]
    recorded = []
    for k in range(k_from, k_to):
        fmu.call(fmu.slave.setReal, commands, [0.02 * np.sin(k * STEP), 0.0, 4000.0, 0.0, 0.0])
        fmu.call(fmu.slave.doStep, k * STEP, STEP)
        recorded.append(fmu.call(fmu.slave.getReal, outputs))
    return np.array(recorded)


def fresh_run(fmu_path, start_values: dict, signals, n: int) -> np.ndarray:
    """The forces of the first n samples from a new instance."""
    fmu = FmuInstance(fmu_path, "fresh")
    try:
        start(fmu, start_values)
        return drive_estimator(fmu, signals, 0, n)
    finally:
        fmu.close()


PLANT_START = {"vehicle": "road_truck_18t", "sensor_profile": 2, "sensor_seed": 7, "road_class": 2,
               "initial_speed": 15.0}


# -- model description ------------------------------------------------------------------------

def variable(fmu_path, name):
    return next(v for v in read_model_description(str(fmu_path)).modelVariables if v.name == name)


def test_display_units_are_the_ones_vehicle_engineers_read(estimator_fmu, plant_fmu):
    shown = {name: variable(estimator_fmu, name).displayUnit for name in
             ("delta", "yaw_rate", "omega_f", "F_x_f", "F_z_rr", "delta_max", "v_standstill")}
    assert shown == {"delta": "deg", "yaw_rate": "deg/s", "omega_f": "rpm", "F_x_f": "kN", "F_z_rr": "kN",
                     "delta_max": "deg", "v_standstill": "km/h"}
    assert variable(plant_fmu, "speed").displayUnit == "km/h"
    assert variable(plant_fmu, "roll_angle").displayUnit == "deg"
    units = {u.name: u for u in read_model_description(str(estimator_fmu)).unitDefinitions}
    degrees = next(d for d in units["rad"].displayUnits if d.name == "deg")
    assert degrees.factor == pytest.approx(180.0 / np.pi) and degrees.offset == 0.0
    kmh = next(d for d in units["m/s"].displayUnits if d.name == "km/h")
    assert kmh.factor == pytest.approx(3.6)


def test_output_dependencies_state_the_feedthrough(estimator_fmu, plant_fmu):
    estimator = read_model_description(str(estimator_fmu))
    inputs = {v for v in estimator.modelVariables if v.causality == "input"}
    assert len(inputs) == 16
    assert len(estimator.outputs) == len(FORCES + DERIVATIVES + ADAPTED) + 2  # + estimator_status, estimate_valid
    for unknown in estimator.outputs:  # direct feedthrough from every input (bad-input hold)
        assert set(unknown.dependencies) == inputs, unknown.variable.name
    assert [u.variable.name for u in estimator.initialUnknowns] == [u.variable.name for u in estimator.outputs]
    plant = read_model_description(str(plant_fmu))
    assert plant.outputs and all(unknown.dependencies == [] for unknown in plant.outputs)
    for description in (estimator, plant):
        cs = description.coSimulation
        assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and not cs.needsExecutionTool


def test_documentation_says_what_the_host_needs(estimator_fmu, plant_fmu):
    import numpy
    import pandas
    for fmu, packages in ((estimator_fmu, [numpy]), (plant_fmu, [numpy, pandas])):
        with zipfile.ZipFile(fmu) as archive:
            index = archive.read("documentation/index.html").decode()
            needs = archive.read("documentation/externalDependencies.txt").decode()
            names = archive.namelist()
        assert "<code>F_x_f" in index or "<code>F_x_f_true" in index
        version = f"{sys.version_info.major}.{sys.version_info.minor}"
        assert f"CPython {version}" in needs and "LD_PRELOAD" in needs and "PYTHONHOME" in needs
        for package in packages:
            assert f"{package.__name__}=={package.__version__}" in needs
        model = Path(fmu).stem
        assert f"binaries/linux64/{model}.so" in names and "binaries/linux64/python_slave.so" in names
        assert not any(n.startswith("binaries/win64") for n in names)  # no binary without the guard


@pytest.mark.parametrize("which", ["estimator", "plant"])
def test_fmutool_check_finds_no_problem(which, estimator_fmu, plant_fmu):
    fmutool = shutil.which("fmutool") or str(Path(sys.executable).parent / "fmutool")
    fmu = estimator_fmu if which == "estimator" else plant_fmu
    done = subprocess.run([fmutool, "-input", str(fmu), "-check"], capture_output=True, text=True, timeout=120)
    output = done.stdout + done.stderr
    assert done.returncode == 0, output
    assert "This FMU seems to be compliant with FMI-2.0" in output, output
    assert "No semantic error against the FMI-2 standard" in output, output
    assert not [line for line in output.splitlines() if "ERROR" in line or "WARNING" in line], output


# -- errors -----------------------------------------------------------------------------------

def test_python_exception_is_an_fmi_error_and_reset_recovers(estimator_fmu, mining_truck, signals):
    start_values = dataclasses.asdict(mining_truck)
    fresh = fresh_run(estimator_fmu, start_values, signals, 120)
    fmu = FmuInstance(estimator_fmu, "faulty host")
    try:
        start(fmu, start_values)
        drive_estimator(fmu, signals, 0, 30)
        # an invalid value reference raises KeyError inside the Python slave
        with pytest.raises(FmuRunError, match=r"(?s)fmi2GetReal failed with status 3 \(error\).*"
                                              r"fmi2GetReal failed: KeyError: 9999"):
            fmu.call(fmu.slave.getReal, [9999])
        with pytest.raises(FmuRunError, match="fmi2DoStep refused: the instance is in the error state"):
            fmu.call(fmu.slave.doStep, 0.3, STEP)
        assert np.isfinite(fmu.call(fmu.slave.getReal, fmu.value_references(FORCE_NAMES))).all()  # getters allowed
        fmu.call(fmu.slave.reset)
        start(fmu, start_values)
        again = drive_estimator(fmu, signals, 0, 120)
    finally:
        fmu.close()
    np.testing.assert_array_equal(again, fresh)


def test_errors_are_logged_even_with_logging_off(estimator_fmu):
    fmu = FmuInstance(estimator_fmu, "quiet", logging_on=False)
    try:
        with pytest.raises(FmuRunError, match="status 3"):
            start(fmu, {"observer": 7})
    finally:
        fmu.close()
    text = fmu.log.text()
    assert "parameter 'observer' = 7" in text
    assert "Levant" not in text  # an ok message, dropped as the host asked


def test_reset_then_run_equals_a_fresh_plant(plant_fmu):
    fmu = FmuInstance(plant_fmu, "plant")
    try:
        start(fmu, PLANT_START)
        first = drive_plant(fmu, 0, 80)
        fmu.call(fmu.slave.reset)
        start(fmu, PLANT_START)
        second = drive_plant(fmu, 0, 80)
    finally:
        fmu.close()
    assert np.ptp(first, axis=0).max() > 0.0  # something moved
    np.testing.assert_array_equal(second, first)


def test_two_estimators_in_one_process_are_independent(estimator_fmu, mining_truck, road_truck, signals):
    scaled = signals.copy()
    scaled[list(INPUT_NAMES)] *= 0.5
    alone_a = fresh_run(estimator_fmu, dataclasses.asdict(mining_truck), signals, 100)
    alone_b = fresh_run(estimator_fmu, dataclasses.asdict(road_truck), scaled, 100)
    a, b = FmuInstance(estimator_fmu, "a"), FmuInstance(estimator_fmu, "b")
    try:
        start(a, dataclasses.asdict(mining_truck))
        start(b, dataclasses.asdict(road_truck))
        together_a, together_b = [], []
        for k in range(0, 100, 10):  # interleaved, ten steps each
            together_a.append(drive_estimator(a, signals, k, k + 10))
            together_b.append(drive_estimator(b, scaled, k, k + 10))
    finally:
        a.close()
        b.close()
    np.testing.assert_array_equal(np.vstack(together_a), alone_a)
    np.testing.assert_array_equal(np.vstack(together_b), alone_b)
    assert np.abs(alone_a - alone_b).max() > 1000.0  # the two runs do differ


# -- FMU state --------------------------------------------------------------------------------

def test_estimator_state_includes_the_hidden_observer_state(estimator_fmu, mining_truck, signals):
    fmu = FmuInstance(estimator_fmu, "state")
    try:
        start(fmu, dataclasses.asdict(mining_truck))
        drive_estimator(fmu, signals, 0, 100)
        state = fmu.call(fmu.slave.getFMUstate)
        ahead = drive_estimator(fmu, signals, 100, 160)
        fmu.call(fmu.slave.setFMUstate, state)
        replay = drive_estimator(fmu, signals, 100, 160)
        serialized = fmu.call(fmu.slave.serializeFMUstate, state)
        fmu.call(fmu.slave.freeFMUstate, state)
        fmu.call(fmu.slave.setFMUstate, fmu.call(fmu.slave.deSerializeFMUstate, serialized))
        from_bytes = drive_estimator(fmu, signals, 100, 160)
    finally:
        fmu.close()
    np.testing.assert_array_equal(replay, ahead)
    np.testing.assert_array_equal(from_bytes, ahead)
    # the observers moved on between the two: a state of the variables alone would not replay
    assert np.abs(ahead[-1] - ahead[0]).max() > 1.0


def test_plant_state_replays_the_integrator_road_and_sensor_noise(plant_fmu):
    fmu = FmuInstance(plant_fmu, "plant state")
    try:
        start(fmu, PLANT_START)
        drive_plant(fmu, 0, 50)
        state = fmu.call(fmu.slave.getFMUstate)
        ahead = drive_plant(fmu, 50, 90)
        fmu.call(fmu.slave.setFMUstate, fmu.call(fmu.slave.deSerializeFMUstate, fmu.call(fmu.slave.serializeFMUstate, state)))
        replay = drive_plant(fmu, 50, 90)
    finally:
        fmu.close()
    np.testing.assert_array_equal(replay, ahead)


def test_set_state_leaves_the_error_state(estimator_fmu, mining_truck, signals):
    fmu = FmuInstance(estimator_fmu, "rollback")
    try:
        start(fmu, dataclasses.asdict(mining_truck))
        drive_estimator(fmu, signals, 0, 50)
        state = fmu.call(fmu.slave.getFMUstate)
        ahead = drive_estimator(fmu, signals, 50, 70)
        with pytest.raises(FmuRunError):
            fmu.call(fmu.slave.getReal, [9999])
        fmu.call(fmu.slave.setFMUstate, state)
        replay = drive_estimator(fmu, signals, 50, 70)
    finally:
        fmu.close()
    np.testing.assert_array_equal(replay, ahead)


# -- resource URIs ----------------------------------------------------------------------------

@pytest.mark.parametrize("form", ["file:/{path}", "file://localhost/{path}", "file:///{path}"])
def test_resource_uri_forms_of_fmi_2_0_5(form, estimator_fmu, mining_truck, signals, tmp_path):
    reference = fresh_run(estimator_fmu, dataclasses.asdict(mining_truck), signals, 40)
    with zipfile.ZipFile(estimator_fmu) as archive:
        archive.extractall(tmp_path)
    uri = form.format(path=str((tmp_path / "resources").resolve()).lstrip("/"))
    fmu = FmuInstance(estimator_fmu, "uri", unzip_directory=str(tmp_path), resource_location=uri)
    try:
        start(fmu, dataclasses.asdict(mining_truck))
        forces = drive_estimator(fmu, signals, 0, 40)
    finally:
        fmu.close()
    np.testing.assert_array_equal(forces, reference)


def test_a_percent_sign_in_a_message_is_text_not_a_format(plant_fmu):
    # a user's string with % in it (here an unknown truck name) must arrive as written, not be
    # read as a printf format on its way to the host's logger, and must not crash the host.
    name = "truck_%s_%n_%d_100%"
    fmu = FmuInstance(plant_fmu, "percent")
    try:
        with pytest.raises(FmuRunError, match="status 3"):
            start(fmu, {"vehicle": name})
    finally:
        fmu.close()
    assert f"parameter 'vehicle' = '{name}' is out of range" in fmu.log.text()
