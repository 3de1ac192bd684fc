"""The two real FMUs co-simulated through FMPy (harness.cosim)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from harness.cosim import estimates_of, run_cosimulation
from harness.fmu_runner import FmuInstance, FmuLog, FmuRunError
from harness.metrics import error_table
from harness.scenario import load_manoeuvre, paper_manoeuvre
from truck_contact_forces import ContactForceEstimator, ObserverSettings
from truck_contact_forces.settings import observer_preset
from truck_contract.codes import PlantMode, SensorProfile
from truck_contract.signals import FORCE_NAMES, INPUT_NAMES
from truck_plant.parameters import load_truck
from fmpy.validation import validate_fmu

PAPER = observer_preset("paper")["parameters"]
DEFAULTS = {}  # the FMU's defaults: the set-up for CAN signals


@pytest.fixture(scope="module")
def step_steer(plant_fmu, estimator_fmu):
    manoeuvre = dataclasses.replace(load_manoeuvre("step_steer", "road_truck_18t"), duration=4.0)
    log = FmuLog()
    frame = run_cosimulation(plant_fmu, estimator_fmu, manoeuvre, {"paper": PAPER, "tuned": DEFAULTS},
                             step=0.01, sensors=SensorProfile.REALISTIC, log=log)
    return manoeuvre, frame, log


def test_plant_fmu_validates(plant_fmu):
    assert validate_fmu(str(plant_fmu)) == []


def test_two_fmus_co_simulate_a_step_steer(step_steer):
    manoeuvre, frame, log = step_steer
    assert len(frame) == 401 and np.isfinite(frame.drop(columns=[]).to_numpy(dtype=float)).all()
    turning = frame.time >= 2.5
    assert (frame.yaw_rate[turning] > 0.05).all() and (frame.F_z_rr_true[turning] > frame.F_z_rl_true[turning]).all()
    assert not [m for m in log.messages if m[1] in ("error", "fatal")]
    truth = frame[["time"] + [f"{n}_true" for n in FORCE_NAMES]]
    table = error_table(estimates_of(frame, "tuned"), truth, FORCE_NAMES, t_from=1.0)
    assert table.loc[["F_y_f", "F_y_r"], "rms_normalised"].max() < 0.05
    assert table.loc[["F_z_fl", "F_z_fr", "F_z_rl", "F_z_rr"], "rms_normalised"].max() < 0.02


def test_estimator_in_the_cosimulation_equals_its_core_on_the_recorded_signals(step_steer):
    manoeuvre, frame, _ = step_steer
    vehicle = load_truck(manoeuvre.vehicle).vehicle
    for label, parameters in (("paper", PAPER), ("tuned", DEFAULTS)):
        settings = ObserverSettings.from_values(**{k: v for k, v in parameters.items()})
        core = ContactForceEstimator(vehicle, settings).run(frame.time, frame[list(INPUT_NAMES)].to_numpy())
        # to round-off: the FMU's clock is t + h, the master's k h; the difference (1e-17 s)
        # reaches the forces through 1/h in the derivative, about 1e-9 relative
        for name in FORCE_NAMES:
            np.testing.assert_allclose(frame[f"{label}.{name}"], core[name], rtol=1e-8, atol=1e-4)


def test_an_estimator_receives_scale_times_the_measured_value_plus_offset(plant_fmu, estimator_fmu):
    """Sensor gain errors and biases between the plant and the estimator (a campaign's variants):
    the estimates are the core's on the recorded (true) plant outputs scaled and offset by hand."""
    manoeuvre = dataclasses.replace(load_manoeuvre("step_steer", "road_truck_18t"), duration=2.0)
    scales, offsets = {"yaw_rate": 1.05, "F_s_fl": 0.9}, {"yaw_rate": 0.002, "delta": 0.01}
    frame = run_cosimulation(plant_fmu, estimator_fmu, manoeuvre, {"tuned": DEFAULTS}, step=0.01,
                             input_scales=scales, input_offsets=offsets)
    received = frame[list(INPUT_NAMES)].copy()
    for name in INPUT_NAMES:
        received[name] = scales.get(name, 1.0) * received[name] + offsets.get(name, 0.0)
    core = ContactForceEstimator(load_truck(manoeuvre.vehicle).vehicle, ObserverSettings()).run(
        frame.time, received.to_numpy())
    for name in FORCE_NAMES:  # to round-off, as above
        np.testing.assert_allclose(frame[f"tuned.{name}"], core[name], rtol=1e-8, atol=1e-4)


def test_paper_scenario_through_the_two_fmus(plant_fmu, estimator_fmu):
    # the plant's prescribed_forces mode is the paper's set-up: the estimator issue's floors hold
    observers = {"st": PAPER,
                 "fo_raw": {"observer": 1, "discretisation": 2, "K_r": 0.1, "K_wf": 4.0, "K_wr": 12.0,
                            "payload_adaptation": False, "spring_tracking": False, "lateral_filter": False}}
    frame = run_cosimulation(plant_fmu, estimator_fmu, paper_manoeuvre(), observers, step=0.001, sensors=SensorProfile.IDEAL,
                             plant_mode=PlantMode.PRESCRIBED_FORCES)
    truth = frame[["time"] + [f"{n}_true" for n in FORCE_NAMES]]
    st = error_table(estimates_of(frame, "st"), truth, FORCE_NAMES, t_from=1.0)
    assert st.loc[["F_x_f", "F_x_r"], "max_abs_error_N"].max() < 10.0
    assert st.loc[["F_y_f", "F_y_r"], "max_abs_error_N"].max() < 15.0
    fo = error_table(estimates_of(frame, "fo_raw"), truth, FORCE_NAMES, t_from=1.0)
    assert fo.loc[["F_x_f", "F_x_r"], "max_abs_error_N"].min() > 1000.0


def test_bad_plant_parameter_is_an_fmi_error_with_the_reason(plant_fmu):
    fmu = FmuInstance(plant_fmu, "plant")
    try:
        fmu.call(fmu.slave.setupExperiment, None, 0.0, 1.0)
        fmu.call(fmu.slave.enterInitializationMode)
        fmu.set_values({"vehicle": "no_such_truck", "road_class": 9})
        with pytest.raises(FmuRunError, match="(?s)status 3 .error.*TruckPlant cannot run: parameter 'vehicle' = 'no_such_truck' is "
                           "out of range: .* must be one of mining_truck_76t, road_truck_18t; parameter 'road_class' = 9"):
            fmu.call(fmu.slave.exitInitializationMode)
        with pytest.raises(FmuRunError, match="fmi2DoStep refused: the instance is in the error state"):
            fmu.call(fmu.slave.doStep, 0.0, 0.01)
    finally:
        fmu.close()
