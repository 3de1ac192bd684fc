"""The core estimator (no FMI): accuracy on the paper's scenario and the bad-input rules."""

from __future__ import annotations

import numpy as np
import pytest

from harness.metrics import error_table
from truck_plant.prescribed_forces import PaperScenario, generate
from truck_contact_forces import ContactForceEstimator, ObserverSettings
from truck_contact_forces.settings import observer_preset
from truck_contract.signals import FORCE_NAMES, INPUT_NAMES, Status

SETTLE = 1.0  # s


@pytest.fixture(scope="module")
def scenario_1khz(mining_truck):
    return generate(PaperScenario(), 1e-3, mining_truck)


PAPER = observer_preset("paper")["parameters"]  # the paper's set-up: its gains, fixed parameters


def run_core(vehicle, signals, **settings):
    estimator = ContactForceEstimator(vehicle, ObserverSettings.from_values(**settings))
    return estimator.run(signals["time"], signals[list(INPUT_NAMES)].to_numpy())


def test_super_twisting_meets_the_papers_floors_at_1khz(mining_truck, scenario_1khz):
    table = error_table(run_core(mining_truck, scenario_1khz, **PAPER), scenario_1khz, FORCE_NAMES, t_from=SETTLE)
    assert table.loc[["F_x_f", "F_x_r"], "max_abs_error_N"].max() < 10.0
    assert table.loc[["F_y_f", "F_y_r"], "max_abs_error_N"].max() < 15.0
    assert table.loc[["F_z_fl", "F_z_fr", "F_z_rl", "F_z_rr"], "rms_normalised"].max() < 1e-4


@pytest.mark.parametrize("observer", [1, 2, 3])
def test_every_observer_is_accurate_at_10ms_with_the_implicit_scheme(mining_truck, observer):
    signals = generate(PaperScenario(), 1e-2, mining_truck)
    table = error_table(run_core(mining_truck, signals, **{**PAPER, "observer": observer}, K_r=0.1, K_wf=6.0,
                                         K_wr=11.0),
                        signals, FORCE_NAMES, t_from=SETTLE)
    assert table["rms_normalised"].max() < 1e-3  # 0.1 % of the peak force


def test_first_order_raw_chatters(mining_truck, scenario_1khz):
    result = run_core(mining_truck, scenario_1khz, observer=1, discretisation=2, K_r=0.1, K_wf=6.0, K_wr=11.0)
    table = error_table(result, scenario_1khz, FORCE_NAMES, t_from=SETTLE)
    # the raw switching term is f +- K: the band is K I_w / r_w around the true force
    band_front = 6.0 * mining_truck.I_w_f / mining_truck.r_w_f
    assert table.loc["F_x_f", "max_abs_error_N"] >= band_front - scenario_1khz.F_x_f_true.abs().max()
    assert table.loc["F_x_f", "max_abs_error_N"] > 1000.0


def test_sample_at_the_same_time_replaces_the_previous_one(mining_truck, scenario_1khz):
    rows = scenario_1khz[list(INPUT_NAMES)].to_numpy()[:50]
    estimator = ContactForceEstimator(mining_truck)
    for k in range(40):
        estimator.update(k * 1e-3, rows[k])
    reference = estimator.update(40e-3, rows[40])
    estimator.update(40e-3, rows[40] * 1.5)   # a first, wrong sample at t = 40 ms ...
    np.testing.assert_array_equal(estimator.update(40e-3, rows[40]), reference)  # ... replaced
    # a time that differs by accumulated round-off (0.1 + 0.2 vs 0.3) is the same instant
    np.testing.assert_array_equal(estimator.update(40e-3 + 5e-17, rows[40]), reference)
    with pytest.raises(ValueError, match="before the previous sample"):
        estimator.update(30e-3, rows[30])


@pytest.fixture
def converged(mining_truck, scenario_1khz):
    """An estimator that has run 2 s of the scenario, and the next input row."""
    estimator = ContactForceEstimator(mining_truck)
    rows = scenario_1khz[list(INPUT_NAMES)].to_numpy()
    for k in range(2000):
        estimator.update(k * 1e-3, rows[k])
    return estimator, rows


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_input_holds_all_forces_and_names_the_signal(converged, value):
    estimator, rows = converged
    held = estimator.forces
    bad = rows[2000].copy()
    bad[INPUT_NAMES.index("a_y")] = value
    np.testing.assert_array_equal(estimator.update(2.0, bad), held)
    assert estimator.status == Status.INPUT_NOT_FINITE and estimator.bad_inputs == ("a_y",)
    # the next finite sample is processed over the whole elapsed time and is accurate again
    estimator.update(2.001, rows[2001])
    assert estimator.status == 0


@pytest.mark.parametrize("name, value", [("yaw_rate", 1e300), ("omega_r", 8031.0), ("T_f", -2e6)])
def test_input_beyond_its_physical_limit_is_refused_like_a_nan(converged, name, value):
    # e.g. a J1939 error value or a unit mix-up (wheel speed in rpm instead of rad/s)
    estimator, rows = converged
    held = estimator.forces
    bad = rows[2000].copy()
    bad[INPUT_NAMES.index(name)] = value
    np.testing.assert_array_equal(estimator.update(2.0, bad), held)
    assert estimator.status == Status.INPUT_NOT_FINITE and estimator.bad_inputs == (name,)


def test_steering_near_90_degrees_holds_lateral_and_vertical_forces(converged):
    estimator, rows = converged
    held = estimator.forces
    bad = rows[2000].copy()
    bad[INPUT_NAMES.index("delta")] = np.radians(89.9)
    forces = estimator.update(2.0, bad)
    assert estimator.status & Status.STEERING_OUT_OF_RANGE
    np.testing.assert_array_equal(forces[2:], held[2:])
    assert np.isfinite(forces).all()


def test_standstill_takes_longitudinal_forces_from_the_body_equation(mining_truck):
    estimator = ContactForceEstimator(mining_truck)
    u = np.zeros(len(INPUT_NAMES))
    u[INPUT_NAMES.index("T_f")] = -3.0e4   # brakes applied: a torque capacity, not a reaction
    u[INPUT_NAMES.index("T_r")] = -5.0e4
    for k in range(10):
        forces = estimator.update(k * 0.01, u)
    assert estimator.status & Status.STANDSTILL
    np.testing.assert_array_equal(forces[:4], 0.0)  # at rest on flat ground: no in-plane force
    assert np.isfinite(forces).all()


def test_paper_mode_sets_lateral_forces_to_zero_when_driving_straight(mining_truck, scenario_1khz):
    estimator = ContactForceEstimator(mining_truck, ObserverSettings.from_values(lateral_mode=1))
    u = scenario_1khz[list(INPUT_NAMES)].to_numpy()[0].copy()
    u[INPUT_NAMES.index("delta")] = 0.0
    forces = estimator.update(0.0, u)
    assert estimator.status & Status.STRAIGHT_LINE_PAPER_MODE
    assert forces[2] == 0.0 and forces[3] == 0.0


def test_status_description():
    assert Status.describe(0) == "ok"
    assert Status.describe(Status.INPUT_NOT_FINITE | Status.STANDSTILL) == \
        "input not finite or beyond its physical limit, all forces held; standstill, longitudinal forces from m*a_x split by static load"


def test_a_force_beyond_what_the_vehicle_can_carry_is_not_valid(mining_truck, scenario_1khz):
    # an air-spring spike inside the input's plausibility limit (1e7 N), read as it is: the wheel
    # load it gives is far beyond LOAD_FACTOR times the static load, so the estimate is flagged
    estimator = ContactForceEstimator(mining_truck, ObserverSettings.from_values(spring_tracking=False))
    rows = scenario_1khz[list(INPUT_NAMES)].to_numpy()
    for k in range(2000):
        estimator.update(k * 1e-3, rows[k])
    spike = rows[2000].copy()
    spike[INPUT_NAMES.index("F_s_rl")] = 9.9e6
    forces = estimator.update(2.0, spike)
    static_rear_wheel = mining_truck.static_wheel_loads()[1]
    assert forces[FORCE_NAMES.index("F_z_rl")] > 10 * static_rear_wheel
    assert estimator.status & Status.FORCE_IMPLAUSIBLE and estimator.status & Status.INVALID
    estimator.update(2.001, rows[2001])  # the next good sample is plausible again
    assert not estimator.status & Status.FORCE_IMPLAUSIBLE


def test_a_single_spring_spike_is_an_outlier_of_the_tracking(converged, mining_truck, scenario_1khz):
    # the same spike with the spring forces tracked (the default, method section 5.6): further from
    # the prediction than the axle's static load, it is only predicted over, and the forces that
    # follow are those of a run without it (two such readings in a row would be measured)
    estimator, rows = converged
    clean = ContactForceEstimator(mining_truck).run(scenario_1khz.time[:2100], rows[:2100])
    spike = rows[2000].copy()
    spike[INPUT_NAMES.index("F_s_rl")] = 9.9e6
    forces = estimator.update(2.0, spike)
    assert not estimator.status & Status.FORCE_IMPLAUSIBLE
    assert abs(forces[FORCE_NAMES.index("F_z_rl")] - clean["F_z_rl"][2000]) < 0.01 * mining_truck.static_wheel_loads()[1]
    for k in range(2001, 2100):
        forces = estimator.update(k * 1e-3, rows[k])
    assert max(abs(forces[i] - clean[name][2099]) for i, name in enumerate(FORCE_NAMES)) < 1.0  # N


def test_the_papers_own_scenario_is_plausible_throughout(mining_truck, scenario_1khz):
    result = ContactForceEstimator(mining_truck).run(scenario_1khz.time, scenario_1khz[list(INPUT_NAMES)].to_numpy())
    assert not np.any(result["estimator_status"] & Status.FORCE_IMPLAUSIBLE)
