"""The real ContactForceEstimator.fmu, built by build_fmu.py, loaded and simulated by FMPy."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from harness.fmu_runner import FmuInstance, FmuLog, FmuRunError, run_estimator_fmu
from harness.metrics import error_table
from truck_plant.prescribed_forces import PaperScenario, generate
from truck_contact_forces import ContactForceEstimator, ObserverSettings
from truck_contact_forces.interface import ROLL_CENTRE_AT_AXLE, estimator_variables
from truck_contact_forces.settings import levant_bound, observer_preset
from truck_contract.fmi import UNITS
from truck_contract.signals import FORCE_NAMES, INPUT_NAMES, Status
from conftest import LEFT_OUT_LATERAL

# docs/method.md section 6.1, written out: the public contract, so that a rename fails here.
CONTRACT_INPUTS = {"delta": "rad", "T_f": "N.m", "T_r": "N.m", "yaw_rate": "rad/s", "omega_f": "rad/s",
               "omega_r": "rad/s", "a_x": "m/s2", "a_y": "m/s2", "F_s_fl": "N", "F_s_fr": "N", "F_s_rl": "N",
               "F_s_rr": "N", "a_z_f": "m/s2", "a_z_r": "m/s2", "a_phi_f": "rad/s2", "a_phi_r": "rad/s2"}
CONTRACT_FORCES = ["F_x_f", "F_x_r", "F_y_f", "F_y_r", "F_z_fl", "F_z_fr", "F_z_rl", "F_z_rr"]
CONTRACT_PARAMETERS = ["m", "I_z", "l_f", "l_r", "I_w_f", "I_w_r", "r_w_f", "r_w_r", "m_a_f", "m_a_r", "I_a_f",
                   "I_a_r", "l_t_f", "l_t_r", "l_s_f", "l_s_r", "h_a_f", "h_a_r", "h_rc_f", "h_rc_r", "observer",
                   "lateral_mode", "K_r", "K_wf", "K_wr", "tau_eq", "alpha_r", "alpha_wf", "alpha_wr",
                   "lambda_r", "lambda_wf", "lambda_wr", "delta_min"]


@pytest.fixture(scope="module")
def model_description(estimator_fmu):
    return read_model_description(str(estimator_fmu))


@pytest.fixture(scope="module")
def paper_signals(mining_truck):
    return generate(PaperScenario(), 1e-3, mining_truck)


def test_fmpy_validate_reports_no_problem(estimator_fmu):
    assert validate_fmu(str(estimator_fmu)) == []


def test_interface_is_the_spec_contract(model_description):
    variables = {v.name: v for v in model_description.modelVariables}
    inputs = {v.name: v.unit for v in model_description.modelVariables if v.causality == "input"}
    assert inputs == CONTRACT_INPUTS
    outputs = [v.name for v in model_description.modelVariables if v.causality == "output"]
    assert outputs[:8] == CONTRACT_FORCES and all(variables[n].unit == "N" for n in CONTRACT_FORCES)
    parameters = {v.name for v in model_description.modelVariables if v.causality == "parameter"}
    assert set(CONTRACT_PARAMETERS) <= parameters
    assert variables["observer"].type == "Integer" and variables["lateral_mode"].type == "Integer"
    assert variables["lateral_mode"].start == "2"   # `lateral` is the default (section 5)


def test_model_description_is_generated_from_the_variable_table(model_description):
    table = estimator_variables()
    described = model_description.modelVariables
    assert [v.name for v in described] == [v.name for v in table]
    for variable, row in zip(described, table):
        assert (variable.causality, variable.variability, variable.type) == (row.causality, row.variability, row.type)
        assert variable.description == row.description and variable.description
        assert (variable.unit or "") == row.unit
    defined = {u.name for u in model_description.unitDefinitions}
    assert {v.unit for v in described if v.unit} <= defined <= set(UNITS)


def test_parameter_start_values_are_the_road_truck_set(model_description, road_truck):
    start = {v.name: v.start for v in model_description.modelVariables if v.causality == "parameter"}
    values = dataclasses.asdict(road_truck)
    for name, value in values.items():
        at_axle = name.startswith("h_rc") and value == values[name.replace("h_rc", "h_a")]
        assert float(start[name]) == (ROLL_CENTRE_AT_AXLE if at_axle else value)
    experiment = model_description.defaultExperiment
    assert (float(experiment.startTime), float(experiment.stopTime), float(experiment.stepSize)) == (0.0, 15.0, 0.01)


def core_outputs(vehicle, signals, **settings):
    estimator = ContactForceEstimator(vehicle, ObserverSettings.from_values(**settings))
    return estimator.run(signals["time"], signals[list(INPUT_NAMES)].to_numpy())


def test_fmu_equals_core_to_round_off_with_direct_feedthrough(estimator_fmu, mining_truck, paper_signals):
    signals = paper_signals.iloc[:3000]
    fmu = run_estimator_fmu(estimator_fmu, signals, dataclasses.asdict(mining_truck))
    core = core_outputs(mining_truck, signals)
    for name in FORCE_NAMES:
        np.testing.assert_allclose(fmu[name], core[name], rtol=1e-13, atol=1e-9)
    np.testing.assert_array_equal(fmu["estimator_status"], core["estimator_status"])


def test_fmpy_simulate_fmu_records_the_estimate_one_step_later(estimator_fmu, mining_truck, paper_signals):
    # FMPy's own master records outputs right after doStep(t, h), i.e. at t + h the estimate
    # for the inputs set at t (documented timing of the FMU).
    signals = paper_signals.iloc[:2001]
    table = np.zeros(len(signals), dtype=[("time", float)] + [(n, float) for n in INPUT_NAMES])
    for name in ("time",) + INPUT_NAMES:
        table[name] = signals[name]
    start = {**dataclasses.asdict(mining_truck), "observer": 3}
    result = simulate_fmu(str(estimator_fmu), start_time=0.0, stop_time=2.0, step_size=1e-3, output_interval=1e-3,
                          input=table,
                          start_values=start, output=list(FORCE_NAMES))
    core = core_outputs(mining_truck, signals, observer=3)
    for name in FORCE_NAMES:
        np.testing.assert_allclose(result[name][1:], core[name][:-1], rtol=1e-13, atol=1e-9)


def test_paper_floors_through_the_fmu(estimator_fmu, mining_truck, paper_signals):
    vehicle = dataclasses.asdict(mining_truck)
    paper = {**vehicle, **observer_preset("paper")["parameters"]}
    st = error_table(run_estimator_fmu(estimator_fmu, paper_signals, paper), paper_signals, FORCE_NAMES, t_from=1.0)
    assert st.loc[["F_x_f", "F_x_r"], "max_abs_error_N"].max() < 10.0
    assert st.loc[["F_y_f", "F_y_r"], "max_abs_error_N"].max() < 15.0
    raw = run_estimator_fmu(estimator_fmu, paper_signals,
                            {**vehicle, "observer": 1, "discretisation": 2, "K_r": 0.1, "K_wf": 6.0, "K_wr": 11.0})
    fo = error_table(raw, paper_signals, FORCE_NAMES, t_from=1.0)
    assert fo.loc[["F_x_f", "F_x_r"], "max_abs_error_N"].min() > 1000.0


def test_bad_inputs_hold_the_forces_flag_and_log_the_signal(estimator_fmu, mining_truck, paper_signals):
    signals = paper_signals.iloc[::10].iloc[:300].reset_index(drop=True)  # 3 s at 10 ms
    bad = signals.copy()
    bad.loc[100:104, "a_y"] = np.nan
    bad.loc[110, "omega_f"] = np.inf
    bad.loc[150:160, "delta"] = np.radians(89.0)
    bad.loc[250:, ["omega_f", "omega_r"]] = 0.0
    log = FmuLog()
    result = run_estimator_fmu(estimator_fmu, bad, dataclasses.asdict(mining_truck), log)
    forces = result[list(FORCE_NAMES)].to_numpy()
    assert np.isfinite(forces).all()
    np.testing.assert_array_equal(forces[100:105], np.repeat(forces[99:100], 5, axis=0))
    assert (result.estimator_status[100:105] == Status.INPUT_NOT_FINITE).all()
    assert not result.estimate_valid[100:105].any() and result.estimate_valid[120:150].all()
    assert (result.estimator_status[150:161] & Status.STEERING_OUT_OF_RANGE).all()
    np.testing.assert_array_equal(forces[150:161, 2:], np.repeat(forces[149:150, 2:], 11, axis=0))
    assert (result.estimator_status[250:] & Status.STANDSTILL).all()
    text = log.text()
    assert "[warning] estimator: t = 1 s: input not finite or beyond its physical limit" in text
    assert "a_y = nan m/s2" in text and "omega_f = inf rad/s" in text
    assert "delta = 1.553 rad, delta_max = 1 rad" in text
    assert "standstill" in text and "cleared: input not finite" in text
    # at initialisation the FMU states its filters' settings (sections 4.5 to 4.7)
    assert ("yaw rate: Kalman differentiator (q_r 3 rad2/s7, noise_r 0.002 rad/s; single-track model, "
            "noise_yaw_model 0.01 rad/s2); wheel speeds: Kalman filters with the torques and a tyre model "
            "(q_wheel_model 1 1/s3, q_wheel_model_bias 1e-05 1/s, noise_T 100 N.m, noise_omega 0.001 rad/s)") in text
    assert ("spring forces: tracked between their frames (noise_F_s 70 N); body roll mode 1 Hz, damping ratio "
            "0.192 at the parameters' spring loads; the axle accelerometers between frames, springs at 1.28 / 1.37 "
            "Hz; the body's heave and pitch on both axles, I_y_s 240000 kg.m2") in text  # the mining truck's (5.6, 5.7)
    assert ("lateral forces: the a_y and yaw balance, each axle's as its load times a smooth force-to-load ratio "
            "(q_lateral_filter 0.5 1/s3, noise_a_y 0.02 m/s2)") in text  # section 5.8


@pytest.mark.parametrize("case", list(LEFT_OUT_LATERAL))
def test_the_start_up_log_says_what_is_left_out(estimator_fmu, mining_truck, paper_signals, case):
    lateral, line = LEFT_OUT_LATERAL[case]
    start = dict(dataclasses.asdict(mining_truck), spring_frequency_f=0.0, spring_frequency_r=0.0, I_y_s=0.0, **lateral)
    log = FmuLog()
    run_estimator_fmu(estimator_fmu, paper_signals.iloc[:20], start, log)
    assert ("; no axle accelerometers (spring frequencies 0); each axle's springs carry a body of their own "
            "(I_y_s 0)") in log.text()
    assert line in log.text()


def test_parameter_out_of_range_is_an_fmi_error_naming_the_parameter(estimator_fmu, mining_truck, paper_signals):
    with pytest.raises(FmuRunError, match="(?s)fmi2ExitInitializationMode failed with status 3 .error.*"
                                          "parameter 'm' = -1 kg is out of range.*'alpha_r' = -1 rad/s3"):
        run_estimator_fmu(estimator_fmu, paper_signals.iloc[:10],
                          {**dataclasses.asdict(mining_truck), "m": -1.0, "alpha_r": -1.0})


def test_fmu_runs_on_its_own_copy_of_the_core(estimator_fmu, tmp_path):
    # The host has a different package under the core's name imported: the FMU must use the
    # copy in its resources/ folder, and leave the host's module where it was.
    host_copy = tmp_path / "truck_contact_forces"
    host_copy.mkdir()
    (host_copy / "__init__.py").write_text('MARKER = "host copy"\n')
    script = tmp_path / "run.py"
    script.write_text(textwrap.dedent(f"""
        import json, sys
        import truck_contact_forces
        from fmpy import simulate_fmu
        results = [simulate_fmu({str(estimator_fmu)!r}, stop_time=0.1, step_size=0.01) for _ in range(2)]
        print(json.dumps({{"host_module": sys.modules["truck_contact_forces"].MARKER,
                          "F_z_fl": [float(r["F_z_fl"][-1]) for r in results]}}))
    """))
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["host_module"] == "host copy"
    assert np.isfinite(report["F_z_fl"]).all() and report["F_z_fl"][0] == report["F_z_fl"][1] > 1000.0  # unsprung weight


def test_communication_points_with_round_off_are_one_instant(estimator_fmu, mining_truck):
    # A master that calls doStep(k h, h): the FMU's own clock (k h + h) and the next point
    # ((k + 1) h) differ by round-off, which must not split one instant into two samples.
    h = 0.01
    signals = generate(PaperScenario(duration=3.0), h, mining_truck)
    k = np.arange(len(signals))
    assert (k[:-1] * h + h != k[1:] * h).any()
    fmu = FmuInstance(estimator_fmu, "round-off")
    try:
        slave = fmu.slave
        inputs, forces = fmu.value_references(INPUT_NAMES), fmu.value_references(FORCE_NAMES)
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        fmu.set_values(dataclasses.asdict(mining_truck))
        slave.exitInitializationMode()
        rows, recorded = signals[list(INPUT_NAMES)].to_numpy(), []
        for step in k:
            slave.setReal(inputs, rows[step].tolist())
            recorded.append(slave.getReal(forces))
            slave.doStep(step * h, h)
    finally:
        fmu.close()
    core = core_outputs(mining_truck, signals)
    np.testing.assert_allclose(np.array(recorded), np.column_stack([core[n] for n in FORCE_NAMES]),
                               rtol=1e-13, atol=1e-9)
