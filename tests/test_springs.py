"""Closed-form checks of the spring forces tracked between their CAN frames (method section 5.6)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from truck_contact_forces import ContactForceEstimator, ObserverSettings
from truck_contact_forces.springs import RollRegressionFilter, SpringForceTracker
from truck_contract.constants import GRAVITY
from truck_contract.signals import INPUT_NAMES
from truck_contract.vehicle import load_vehicle_parameters

ROAD = load_vehicle_parameters("road_truck_18t")
STEP, FRAME = 0.01, 0.1  # s: the communication step, the ASC4 period
SPRINGS = [INPUT_NAMES.index(f"F_s_{corner}") for corner in ("fl", "fr", "rl", "rr")]
WEIGHT = ROAD.m * GRAVITY
LOADS = (WEIGHT * ROAD.front_axle_share, WEIGHT * (1.0 - ROAD.front_axle_share))  # N, static axle loads


def frames(signal, times):
    """`signal` sampled on the 100 ms frames and held between them, as a CAN receiver sees it."""
    return signal(np.floor(times / FRAME + 1e-6) * FRAME)


def regression(noise=1.0, hold_max=0.1, q_gain=1.0, q_level=1e-6, q_rate=1e-6):
    return RollRegressionFilter(q_gain, q_level, q_rate, noise, hold_max, gain_variance=1e8, rate_variance=1e4)


def test_the_regression_learns_the_roll_gain_and_follows_a_y_between_frames():
    # D = G a_y exactly, G = -850 N/(m/s2) (the road truck's front springs), a_y a 0.5 Hz sine at
    # 10 ms, D on 100 ms frames: once G is learnt, D between the frames is G a_y(t), not the held frame
    gain = -850.0
    times = np.arange(0.0, 20.0, STEP)
    a_y = 2.0 * np.sin(math.pi * times)
    held = frames(lambda t: gain * 2.0 * np.sin(math.pi * t), times)
    f = regression()
    out = np.array([f.step(STEP if k else 0.0, z, a) for k, (z, a) in enumerate(zip(held, a_y))])
    late = times > 10.0
    truth = gain * a_y
    assert f.x[0] == pytest.approx(gain, rel=1e-3)
    assert np.max(np.abs(out[late] - truth[late])) < 2.0           # N, of a 1700 N amplitude
    assert np.max(np.abs(held[late] - truth[late])) > 400.0        # what the held frames would give


def test_the_regression_averages_the_noise_of_single_frames():
    # a steady turn: D = -1700 N constant with 100 N of noise per frame, a_y = 2 m/s2
    rng = np.random.default_rng(3)
    times = np.arange(0.0, 30.0, STEP)
    noise = rng.normal(0.0, 100.0, int(times[-1] / FRAME) + 2)
    held = -1700.0 + noise[np.floor(times / FRAME + 1e-6).astype(int)]
    f = regression(noise=100.0, q_gain=1e-4, q_level=1e-2, q_rate=1e-6)
    out = np.array([f.step(STEP if k else 0.0, z, 2.0) for k, z in enumerate(held)])
    late = times > 10.0
    assert np.std(out[late] - (-1700.0)) < 0.3 * np.std(held[late] - (-1700.0))


def test_a_repeated_value_within_hold_max_is_a_held_frame():
    f = regression(hold_max=0.1)
    f.step(0.0, 100.0, 1.0)
    f.step(STEP, 300.0, 1.0)        # a new frame: measured
    measured = f.get_state()
    f.step(STEP, 300.0, 1.0)        # held: only predicted, the last measurement stays
    assert f.last_measurement == 300.0 and f.held_time == pytest.approx(STEP)
    assert f.P[3] > measured[2][3]  # the variance of r grew: no update
    for _ in range(10):
        f.step(STEP, 300.0, 1.0)
    assert f.held_time == 0.0       # beyond hold_max the constant value is measured


def test_constant_spring_forces_pass_through_bit_for_bit():
    # a truck at rest or driving straight on a flat road: nothing to track, nothing changed
    tracker = SpringForceTracker(ROAD, 70.0, 2.25, 2.5e-7, 2.25e-6, 0.0225, 0.1)
    springs = (61234.5, 58765.25, 43000.0, 44000.125)
    for k in range(200):
        assert tracker.step(STEP if k else 0.0, springs, 0.0, LOADS) == springs


def test_the_sum_is_carried_forward_between_frames():
    # the axle's load rising at 20 kN/s (braking): the held frames lag by up to 2 kN, the tracked
    # sum follows the ramp (the constant-jerk model holds it exactly once converged)
    tracker = SpringForceTracker(ROAD, 70.0, 2.25, 2.5e-7, 2.25e-6, 0.0225, 0.1)
    times = np.arange(0.0, 5.0, STEP)
    ramp = lambda t: 60000.0 + 20000.0 * t
    held = frames(ramp, times)
    out = np.array([tracker.step(STEP if k else 0.0, (0.5 * z, 0.5 * z, 44000.0, 44000.0), 0.0, LOADS)
                    for k, z in enumerate(held)])
    late = times > 3.0
    tracked_sum = out[late, 0] + out[late, 1]
    assert np.max(np.abs(tracked_sum - ramp(times[late]))) < 50.0
    assert np.max(np.abs(held[late] - ramp(times[late]))) >= 1790.0


def test_the_tracker_scales_with_the_axle_loads_and_the_anti_roll_bars():
    tracker = SpringForceTracker(ROAD, 70.0, 2.0, 3.0, 5.0, 7.0, 0.1)
    springs = (0.45 * LOADS[0], 0.45 * LOADS[0], 0.45 * LOADS[1], 0.45 * LOADS[1])
    for loads in (LOADS, (0.6 * LOADS[0], 2.0 * LOADS[1])):  # empty, laden: the payload adaptation's loads
        tracker.step(STEP, springs, 0.0, loads)
        front, rear = loads
        roll_front = front / (1.0 + ROAD.roll_stiffness_ratio_f)
        assert tracker.sums[0].q == pytest.approx(2.0 * front ** 2)
        assert tracker.sums[0].noise == pytest.approx(math.sqrt(2.0) * 70.0)
        assert tracker.sums[1].outlier_limit == pytest.approx(rear)
        d = tracker.differences[0]
        assert (d.q_gain, d.q_level, d.q_rate) == pytest.approx((3.0 * roll_front ** 2, 5.0 * roll_front ** 2,
                                                                7.0 * roll_front ** 2))
        assert tracker.differences[1].q_level == pytest.approx(5.0 * (rear / (1.0 + ROAD.roll_stiffness_ratio_r)) ** 2)


def test_the_estimator_uses_the_tracked_springs_unless_switched_off():
    # a turn-in at 10 m/s: a_y rises to 2 m/s2 and falls back, the springs' difference follows it
    # (D = -850 N/(m/s2) a_y per axle) but reaches the estimator on 100 ms frames. The wheel loads
    # from the tracked springs stay close to those from springs read at every step; from the
    # held frames they lag by up to 100 ms of roll, amplified by (1 + q) l_s / l_t
    times = np.arange(0.0, 24.0, STEP)
    a_y = 1.0 - np.cos(2.0 * math.pi * times / 8.0)
    inputs = np.zeros((times.size, len(INPUT_NAMES)))
    inputs[:, INPUT_NAMES.index("omega_f")] = 10.0 / ROAD.r_w_f
    inputs[:, INPUT_NAMES.index("omega_r")] = 10.0 / ROAD.r_w_r
    inputs[:, INPUT_NAMES.index("a_y")] = a_y
    static = ROAD.static_wheel_loads()
    every_step = inputs.copy()
    for j, i in enumerate(SPRINGS):
        spring = static[j // 2] - (ROAD.m_a_f if j < 2 else ROAD.m_a_r) * GRAVITY / 2.0
        every_step[:, i] = spring + (-425.0 if j % 2 == 0 else 425.0) * a_y
        inputs[:, i] = every_step[frames(lambda t: np.round(t / STEP).astype(int), times), i]
    truth = ContactForceEstimator(ROAD, ObserverSettings(spring_tracking=False)).run(times, every_step)
    raw = ContactForceEstimator(ROAD, ObserverSettings(spring_tracking=False)).run(times, inputs)
    tracked = ContactForceEstimator(ROAD, ObserverSettings()).run(times, inputs)
    late = times > 8.0  # the second and third turn: G learnt in the first
    for name in ("F_z_fl", "F_z_fr", "F_z_rl", "F_z_rr"):
        raw_error = np.max(np.abs(raw[name][late] - truth[name][late]))
        tracked_error = np.max(np.abs(tracked[name][late] - truth[name][late]))
        assert raw_error > 100.0                 # N: a held frame is up to 100 ms of roll old
        assert tracked_error < 0.02 * raw_error     # measured: 0.3-0.6 N of 115 N


def test_one_reading_an_axle_load_off_is_an_outlier_two_in_a_row_are_a_real_change():
    tracker = SpringForceTracker(ROAD, 70.0, 2.25, 2.5e-7, 2.25e-6, 0.0225, 0.1)
    front_load = LOADS[0]
    springs = (0.45 * front_load, 0.45 * front_load, 43000.0, 44000.0)
    for k in range(50):
        tracker.step(STEP if k else 0.0, springs, 0.0, LOADS)
    spike = (springs[0] + 1.2 * front_load,) + springs[1:]   # beyond one axle load from the prediction
    assert tracker.step(STEP, spike, 0.0, LOADS) == pytest.approx(springs, abs=1e-6)
    assert tracker.sums[0].after_outlier and tracker.differences[0].after_outlier
    back = tracker.step(STEP, springs, 0.0, LOADS)                   # the next reading is measured again
    assert back == pytest.approx(springs, abs=1e-6)
    tracker.step(STEP, spike, 0.0, LOADS)                        # a real change: an outlier once,
    moved = tracker.step(STEP, (spike[0] + 1.0,) + spike[1:], 0.0, LOADS)  # then measured
    assert moved[0] > springs[0] + 0.1 * front_load


def test_the_dampers_force_difference_follows_the_rate_of_the_spring_force_difference():
    # the body rolling steadily against the rear axle, its spring-force difference falling at
    # 3 kN/s with a_y = 0 (the remainder r of the regression): the dampers at the spring line add
    # tau dD/dt = tau (-3 kN/s), which the tracker gives from its state dr/dt once converged
    tracker = SpringForceTracker(ROAD, 70.0, 2.25, 2.5e-7, 2.25e-6, 0.0225, 0.1)
    times = np.arange(0.0, 6.0, STEP)
    difference = lambda t: 2000.0 - 3000.0 * t
    held = frames(difference, times)
    for k, d in enumerate(held):
        tracker.step(STEP if k else 0.0, (44000.0, 44000.0, 0.5 * (88000.0 + d), 0.5 * (88000.0 - d)), 0.0, LOADS)
    front, rear = tracker.damper_differences(tracker.static_spring_loads)
    assert rear == pytest.approx(ROAD.damper_time_constant_r * -3000.0, rel=0.02)
    assert abs(front) < 1.0  # N: the front axle does not roll
    paper = SpringForceTracker(load_vehicle_parameters("road_truck_18t"), 70.0, 2.25, 2.5e-7, 2.25e-6, 0.0225, 0.1)
    paper.damper_time_constants = (0.0, 0.0)  # the paper's model: no dampers
    paper.step(STEP, (44000.0, 44000.0, 45000.0, 43000.0), 0.0, LOADS)
    assert paper.damper_differences(paper.static_spring_loads) == (0.0, 0.0)


def test_the_damper_time_constants_go_with_the_inverse_square_root_of_the_spring_loads():
    # springs levelled to half the parameters' load (an emptied truck): k_s halves, the dampers
    # keep their damping ratio (c_s by 1/sqrt(2)), so tau = c_s / k_s grows by sqrt(2)
    tracker = SpringForceTracker(ROAD, 70.0, 2.25, 2.5e-7, 2.25e-6, 0.0225, 0.1)
    tracker.differences[0].x = (0.0, 0.0, 1000.0)  # dr/dt [N/s]
    tracker.differences[1].x = (0.0, 0.0, -2000.0)
    static = tracker.static_spring_loads
    assert tracker.damper_differences(static) == pytest.approx((ROAD.damper_time_constant_f * 1000.0,
                                                                ROAD.damper_time_constant_r * -2000.0), rel=1e-15)
    half = tracker.damper_differences((0.5 * static[0], 0.5 * static[1]))
    assert half == pytest.approx((math.sqrt(2.0) * ROAD.damper_time_constant_f * 1000.0,
                                  math.sqrt(2.0) * ROAD.damper_time_constant_r * -2000.0), rel=1e-12)
