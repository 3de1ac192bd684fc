"""Closed-form checks of the spring forces tracked between their CAN frames (method section 5.6): the pure
functions of `truck_contact_forces.springs` (`spring_tracker_step`, `spring_difference_step`, `body_roll_model_step`,
...) stepped from their NamedTuple states."""

from __future__ import annotations

import math

import numpy as np
import pytest

import dataclasses
import inspect

from truck_contact_forces import ContactForceEstimator, ObserverSettings
from truck_contact_forces import springs as springs_module
from truck_contact_forces.payload import static_spring_loads
from truck_contact_forces.springs import (BodyRollState, ModeFilterState, SpringTrackerState, body_roll_damping_ratio,
                                         body_roll_model_step, damper_time_constants_at, mode_value, oscillator_step,
                                         roll_stiffness_ratios_at,
                                         spring_constants, spring_difference_step, spring_stiffnesses,
                                         spring_tracker_step)
from truck_contract.constants import GRAVITY
from truck_contract.signals import INPUT_NAMES

from truck_contract.vehicle import load_vehicle_parameters

ROAD = load_vehicle_parameters("road_truck_18t")
STEP, FRAME = 0.01, 0.1  # s: the communication step, the ASC4 period
SPRINGS = [INPUT_NAMES.index(f"F_s_{corner}") for corner in ("fl", "fr", "rl", "rr")]
WEIGHT = ROAD.m * GRAVITY
LOADS = (WEIGHT * ROAD.front_axle_share, WEIGHT * (1.0 - ROAD.front_axle_share))  # N, static axle loads
SPRING_LOADS = static_spring_loads(ROAD)  # N, static spring loads


def frames(signal, times):
    """`signal` sampled on the 100 ms frames and held between them, as a CAN receiver sees it."""
    return signal(np.floor(times / FRAME + 1e-6) * FRAME)


NO_AXLES = (0.0, 0.0, 0.0, 0.0)  # the axle accelerometers (a_z_f, a_z_r, a_phi_f, a_phi_r): at rest


class Regression:
    """The spring-force difference filter (`spring_difference_step`) with its roll mode off (stiffness 0): D = G y + r
    alone, no outlier limit; `state` its `ModeFilterState` after the last sample."""

    def __init__(self, noise=1.0, hold_max=0.1, q_gain=1.0, q_level=1e-6, q_rate=1e-6):
        self.noise, self.hold_max = noise, hold_max
        self.q_gain, self.q_level, self.q_rate = q_gain, q_level, q_rate
        self.extras_start = (1e8, noise * noise, 1e4)
        self.state = ModeFilterState()

    def step(self, h, z, y):
        self.state, value = spring_difference_step(self.state, h, z, 0.0, 0.0, 0.0, 0.0, y, 0.0, self.q_gain,
                                                   self.q_level, self.q_rate, self.extras_start, self.noise,
                                                   self.hold_max, math.inf)
        return value


def regression(**settings):
    return Regression(**settings)


def tracker_settings(noise, q_sum, q_gain, q_level, q_rate, hold_max):
    """The settings of the spring tracking: the noise of one spring force [N], the intensities per squared load of
    section 5.6 and hold_max [s]."""
    return ObserverSettings.from_values(noise_F_s=noise, q_F_s_sum=q_sum, q_F_s_gain=q_gain, q_F_s_level=q_level,
                            q_F_s_rate=q_rate, hold_max=hold_max)


class Tracker:
    """`spring_tracker_step` of a vehicle and settings, `state` its `SpringTrackerState` after the last sample."""

    def __init__(self, vehicle, noise, q_sum, q_gain, q_level, q_rate, hold_max):
        self.vehicle = vehicle
        self.settings = tracker_settings(noise, q_sum, q_gain, q_level, q_rate, hold_max)
        self.constants = spring_constants(vehicle, self.settings.springs)
        self.state = SpringTrackerState()

    def step(self, h, springs, a_y, axle_accelerations, loads, spring_loads, pitch_inertia=0.0, roll_lever=None):
        """The tracked springs, the dampers' forces, the body's roll and pitch accelerations of one sample."""
        self.state, *out = spring_tracker_step(self.state, self.constants, h, springs, a_y, axle_accelerations,
                                               loads, spring_loads, pitch_inertia, roll_lever, self.vehicle,
                                               self.settings.springs, self.settings.kalman)
        return tuple(out)


def tracked(tracker, h, springs, a_y=0.0, axles=NO_AXLES, loads=LOADS, spring_loads=SPRING_LOADS):
    """The tracker's spring forces of one sample."""
    return tracker.step(h, springs, a_y, axles, loads, spring_loads)[0]


def roll_responses(frequency, h, a_y, zeta):
    """(y, dy/dt) of `body_roll_model_step` at each sample of a_y, the first at h = 0, the others h [s] apart, from
    the state before the first sample, with the roll mode at `frequency` [Hz] and the damping ratio zeta [-]."""
    state, out = BodyRollState(), []
    for k, a in enumerate(a_y):
        state, y, rate = body_roll_model_step(state, h if k else 0.0, a, 2.0 * math.pi * frequency, zeta)
        out.append((y, rate))
    return np.array(out)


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
    assert f.state.x[2] == pytest.approx(gain, rel=1e-3)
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
    measured = f.state
    f.step(STEP, 300.0, 1.0)        # held: only predicted, the last measurement stays
    assert f.state.last_measurement == 300.0 and f.state.held_time == pytest.approx(STEP)
    assert f.state.P[12] > measured.P[12]  # the variance of r grew: no update
    for _ in range(10):
        f.step(STEP, 300.0, 1.0)
    assert f.state.held_time == 0.0       # beyond hold_max the constant value is measured


def test_constant_spring_forces_pass_through_bit_for_bit():
    # a truck at rest or driving straight on a flat road: nothing to track, nothing changed
    tracker = Tracker(ROAD, 70.0, 2.25, 2.5e-7, 2.25e-6, 0.0225, 0.1)
    springs = (61234.5, 58765.25, 43000.0, 44000.125)
    for k in range(200):
        assert tracked(tracker, STEP if k else 0.0, springs) == springs


def test_the_sum_is_carried_forward_between_frames():
    # the axle's load rising at 20 kN/s (braking): the held frames lag by up to 2 kN, the tracked
    # sum follows the ramp (the constant-jerk model holds it exactly once converged)
    tracker = Tracker(ROAD, 70.0, 2.25, 2.5e-7, 2.25e-6, 0.0225, 0.1)
    times = np.arange(0.0, 5.0, STEP)
    ramp = lambda t: 60000.0 + 20000.0 * t
    held = frames(ramp, times)
    out = np.array([tracked(tracker, STEP if k else 0.0, (0.5 * z, 0.5 * z, 44000.0, 44000.0))
                    for k, z in enumerate(held)])
    late = times > 3.0
    tracked_sum = out[late, 0] + out[late, 1]
    assert np.max(np.abs(tracked_sum - ramp(times[late]))) < 50.0
    assert np.max(np.abs(held[late] - ramp(times[late]))) >= 1790.0


def recording(monkeypatch, name):
    """The arguments (by name) of each call `spring_tracker_step` makes to springs.`name`, which still runs."""
    function = getattr(springs_module, name)
    signature, calls = inspect.signature(function), []

    def recorded(*args, **kwargs):
        bound = signature.bind(*args, **kwargs)
        bound.apply_defaults()
        calls.append(bound.arguments)
        return function(*args, **kwargs)
    monkeypatch.setattr(springs_module, name, recorded)
    return calls


def test_the_tracker_scales_with_the_axle_loads_and_the_anti_roll_bars(monkeypatch):
    # what the tracker gives its filters at each step: the sums' and differences' intensities, noise and outlier
    # limits for the axle loads of that step (the filters' parameters are no state: they are arguments)
    sums, differences = recording(monkeypatch, "spring_sum_step"), recording(monkeypatch, "spring_difference_step")
    tracker = Tracker(ROAD, 70.0, 2.0, 3.0, 5.0, 7.0, 0.1)
    springs = (0.45 * LOADS[0], 0.45 * LOADS[0], 0.45 * LOADS[1], 0.45 * LOADS[1])
    for loads in (LOADS, (0.6 * LOADS[0], 2.0 * LOADS[1])):  # empty, laden: the payload adaptation's loads
        del sums[:], differences[:]
        tracked(tracker, STEP, springs, loads=loads)
        assert len(sums) == 2 and len(differences) == 4  # per axle: the sum, the forces' and the body's difference
        front, rear = loads
        roll_front = front / (1.0 + ROAD.roll_stiffness_ratio_f)
        assert sums[0]["q"] == pytest.approx(2.0 * front ** 2)
        assert sums[0]["noise"] == pytest.approx(math.sqrt(2.0) * 70.0)
        assert sums[1]["outlier_limit"] == pytest.approx(rear)
        d = differences[0]  # the front axle's forces' filter
        assert (d["q_gain"], d["q_level"], d["q_rate"]) == pytest.approx((3.0 * roll_front ** 2, 5.0 * roll_front ** 2,
                                                                         7.0 * roll_front ** 2))
        assert differences[2]["q_level"] == pytest.approx(5.0 * (rear / (1.0 + ROAD.roll_stiffness_ratio_r)) ** 2)
        # the filters' start scales are the sample's own spring loads', whatever the adaptation has weighed
        # (before the first weighing its loads are the parameters', another payload's for a mismatched set)
        start_front = springs[0] + springs[1] + ROAD.m_a_f * GRAVITY  # N
        q_front = roll_stiffness_ratios_at(ROAD, (springs[0] + springs[1], springs[2] + springs[3]))[0]
        start_roll = start_front / (1.0 + q_front)
        assert sums[0]["extras_start"][1:] == pytest.approx((start_front ** 2, start_front ** 2))
        assert d["extras_start"] == pytest.approx(((2.0 * start_roll / GRAVITY) ** 2, 2.0 * 70.0 ** 2, start_roll ** 2))


def test_the_anti_roll_bars_keep_their_stiffness_as_the_springs_level():
    static = static_spring_loads(ROAD)
    assert roll_stiffness_ratios_at(ROAD, static) == (ROAD.roll_stiffness_ratio_f, ROAD.roll_stiffness_ratio_r)
    half_loads = (0.5 * static[0], 0.5 * static[1])
    half = roll_stiffness_ratios_at(ROAD, half_loads, static)
    assert half == pytest.approx((2.0 * ROAD.roll_stiffness_ratio_f, 2.0 * ROAD.roll_stiffness_ratio_r))
    # q k_s: the bars' stiffness, the same at any load
    heave_static, heave_half = spring_stiffnesses(ROAD, static), spring_stiffnesses(ROAD, half_loads)
    assert half[1] * heave_half[1] == pytest.approx(ROAD.roll_stiffness_ratio_r * heave_static[1])
    assert roll_stiffness_ratios_at(ROAD, (0.0, -1.0), static) == (ROAD.roll_stiffness_ratio_f,
                                                                   ROAD.roll_stiffness_ratio_r)


def test_the_estimator_uses_the_tracked_springs_unless_switched_off():
    # a turn-in at 10 m/s: a_y rises to 2 m/s2 and falls back, the springs' difference follows it
    # through the body's roll mode (D = -850 N/(m/s2) y per axle) but reaches the estimator on
    # 100 ms frames. The wheel loads from the tracked springs stay close to those from springs
    # read at every step; from the held frames they lag by up to 100 ms of roll, amplified by
    # (1 + q) l_s / l_t. No dampers: the springs read at every step carry no damper force.
    vehicle = dataclasses.replace(ROAD, damper_time_constant_f=0.0, damper_time_constant_r=0.0)
    times = np.arange(0.0, 24.0, STEP)
    a_y = 1.0 - np.cos(2.0 * math.pi * times / 8.0)
    y = roll_responses(vehicle.body_roll_frequency, STEP, a_y, 0.0)[:, 0]  # no dampers: undamped
    inputs = np.zeros((times.size, len(INPUT_NAMES)))
    inputs[:, INPUT_NAMES.index("omega_f")] = 10.0 / ROAD.r_w_f
    inputs[:, INPUT_NAMES.index("omega_r")] = 10.0 / ROAD.r_w_r
    inputs[:, INPUT_NAMES.index("a_y")] = a_y
    static = ROAD.static_wheel_loads()
    every_step = inputs.copy()
    for j, i in enumerate(SPRINGS):
        spring = static[j // 2] - (ROAD.m_a_f if j < 2 else ROAD.m_a_r) * GRAVITY / 2.0
        every_step[:, i] = spring + (-425.0 if j % 2 == 0 else 425.0) * y
        inputs[:, i] = every_step[frames(lambda t: np.round(t / STEP).astype(int), times), i]
    truth = ContactForceEstimator(vehicle, ObserverSettings.from_values(spring_tracking=False)).run(times, every_step)
    raw = ContactForceEstimator(vehicle, ObserverSettings.from_values(spring_tracking=False)).run(times, inputs)
    tracked = ContactForceEstimator(vehicle, ObserverSettings()).run(times, inputs)
    late = times > 8.0  # the second and third turn: G learnt in the first
    for name in ("F_z_fl", "F_z_fr", "F_z_rl", "F_z_rr"):
        raw_error = np.max(np.abs(raw[name][late] - truth[name][late]))
        tracked_error = np.max(np.abs(tracked[name][late] - truth[name][late]))
        assert raw_error > 100.0                 # N: a held frame is up to 100 ms of roll old
        # measured 13-31 N of 124-125 N: the turn-in's frames kick the axles' roll modes, which, coupled through the
        # body (ROLL_COUPLING 0.7) and without dampers, ring undamped (uncoupled: 0.4-1.0 N; section 5.7)
        assert tracked_error < 0.4 * raw_error


def test_one_reading_an_axle_load_off_is_an_outlier_two_in_a_row_are_a_real_change():
    tracker = Tracker(ROAD, 70.0, 2.25, 2.5e-7, 2.25e-6, 0.0225, 0.1)
    front_load = LOADS[0]
    springs = (0.45 * front_load, 0.45 * front_load, 43000.0, 44000.0)
    for k in range(50):
        tracked(tracker, STEP if k else 0.0, springs)
    spike = (springs[0] + 1.2 * front_load,) + springs[1:]   # beyond one axle load from the prediction
    assert tracked(tracker, STEP, spike) == pytest.approx(springs, abs=1e-6)
    assert tracker.state.sums[0].after_outlier and tracker.state.differences[0].after_outlier
    back = tracked(tracker, STEP, springs)                   # the next reading is measured again
    assert back == pytest.approx(springs, abs=1e-6)
    tracked(tracker, STEP, spike)                            # a real change: an outlier once,
    moved = tracked(tracker, STEP, (spike[0] + 1.0,) + spike[1:])  # then measured
    assert moved[0] > springs[0] + 0.1 * front_load


def test_the_dampers_force_difference_follows_the_rate_of_the_spring_force_difference():
    # the body rolling steadily against the rear axle, its spring-force difference falling at
    # 3 kN/s with a_y = 0 (the remainder r of the regression): the dampers at the spring line add
    # tau dD/dt = tau (-3 kN/s), which the tracker gives from its state dr/dt once converged
    tracker = Tracker(ROAD, 70.0, 2.25, 2.5e-7, 2.25e-6, 0.0225, 0.1)
    times = np.arange(0.0, 6.0, STEP)
    difference = lambda t: 2000.0 - 3000.0 * t
    held = frames(difference, times)
    for k, d in enumerate(held):
        _, dampers, _, _ = tracker.step(STEP if k else 0.0,
                                        (44000.0, 44000.0, 0.5 * (88000.0 + d), 0.5 * (88000.0 - d)),
                                        0.0, NO_AXLES, LOADS, SPRING_LOADS)
    sum_front, sum_rear, front, rear = dampers
    assert rear == pytest.approx(ROAD.damper_time_constant_r * -3000.0, rel=0.02)
    assert abs(front) < 1.0  # N: the front axle does not roll
    assert (sum_front, sum_rear) == (0.0, 0.0)  # N: the axles at rest, no heave
    paper = Tracker(dataclasses.replace(ROAD, damper_time_constant_f=0.0, damper_time_constant_r=0.0),
                    70.0, 2.25, 2.5e-7, 2.25e-6, 0.0225, 0.1)  # the paper's model: no dampers
    _, dampers, _, _ = paper.step(STEP, (44000.0, 44000.0, 45000.0, 43000.0), 0.0, (1.0, -2.0, 3.0, 0.5), LOADS,
                               SPRING_LOADS)
    assert dampers == (0.0, 0.0, 0.0, 0.0)


def test_the_damper_time_constants_go_with_the_inverse_square_root_of_the_spring_loads():
    # springs levelled to half the parameters' load (an emptied truck): k_s halves, the dampers
    # keep their damping ratio (c_s by 1/sqrt(2)), so tau = c_s / k_s grows by sqrt(2)
    static = spring_constants(ROAD, tracker_settings(70.0, 2.25, 2.5e-7, 2.25e-6, 0.0225, 0.1).springs).static_spring_loads
    assert static == static_spring_loads(ROAD)
    assert damper_time_constants_at(ROAD, static) == (ROAD.damper_time_constant_f, ROAD.damper_time_constant_r)
    assert damper_time_constants_at(ROAD, static, static) == (ROAD.damper_time_constant_f, ROAD.damper_time_constant_r)
    half = damper_time_constants_at(ROAD, (0.5 * static[0], 0.5 * static[1]), static)
    assert half == pytest.approx((math.sqrt(2.0) * ROAD.damper_time_constant_f,
                                  math.sqrt(2.0) * ROAD.damper_time_constant_r), rel=1e-12)


def test_the_body_roll_model_is_the_damped_oscillator_in_closed_form():
    # a_y stepping from 0 to 1 m/s2: y(t) = 1 - exp(-zeta w t) (cos(w_d t) + zeta w / w_d sin(w_d t)),
    # w = 2 pi 1.7 Hz, zeta 0.075 (the road truck's), w_d = w sqrt(1 - zeta^2); the trapezoidal rule
    # at 1 ms is within 1e-3 of it (the step's ramp over the first millisecond included)
    frequency, zeta, step = 1.7, 0.075, 1e-3
    out = roll_responses(frequency, step, [0.0] + [1.0] * 3000, zeta)[1:]
    times = np.arange(1, 3001) * step - 0.5 * step  # the ramp of the first step is a step half a step late
    w = 2.0 * math.pi * frequency
    w_d = w * math.sqrt(1.0 - zeta ** 2)
    decay = np.exp(-zeta * w * times)
    y = 1.0 - decay * (np.cos(w_d * times) + zeta * w / w_d * np.sin(w_d * times))
    rate = decay * (w * w / w_d) * np.sin(w_d * times)
    assert np.max(np.abs(out[:, 0] - y)) < 1e-3
    assert np.max(np.abs(out[:, 1] - rate)) < 1e-2 * np.max(rate)
    assert np.max(out[:, 0]) > 1.7  # lightly damped: it overshoots (exp(-pi zeta / sqrt(1 - zeta^2)) = 0.79)


def test_the_body_roll_model_has_unit_static_gain_and_is_stable_for_any_step():
    omega = 2.0 * math.pi * 1.7  # no damping, steps far beyond the period: bounded all the same
    state, _, _ = body_roll_model_step(BodyRollState(), 0.0, 2.0, omega, 0.0)
    state, y, rate = body_roll_model_step(state, 0.01, 2.0, omega, 0.0)
    assert (y, rate) == (2.0, 0.0)  # at rest at a steady a_y
    for h in (0.001, 0.1, 10.0, 1e6):
        state, _, _ = body_roll_model_step(state, h, -3.0, omega, 0.0)
        assert abs(state.y + 3.0) <= 5.0 + 1e-9
    off = BodyRollState()  # no roll mode (w = 0): the regression on a_y itself, bit for bit
    samples = ((0.0, 1.25), (0.01, -0.3), (0.01, 7.0))
    out = []
    for h, a in samples:
        off, y, rate = body_roll_model_step(off, h, a, 0.0, 0.5)
        out.append((y, rate))
    assert out == [(1.25, 0.0), (-0.3, 0.0), (7.0, 0.0)]


def test_the_roll_damping_ratio_is_pi_f_times_damping_over_stiffness():
    # both axles alike: zeta = pi f tau / (1 + q); without dampers, or without spring loads, none
    same = dataclasses.replace(ROAD, roll_stiffness_ratio_f=5.0, roll_stiffness_ratio_r=5.0)
    loads = static_spring_loads(same)  # N, where q is the parameters' (roll_stiffness_ratios_at)
    assert body_roll_damping_ratio(same, loads, (0.08, 0.08)) == pytest.approx(
        math.pi * ROAD.body_roll_frequency * 0.08 / 6.0, rel=1e-14)
    assert body_roll_damping_ratio(same, loads, (0.0, 0.0)) == 0.0
    assert body_roll_damping_ratio(same, (0.0, -1.0), (0.08, 0.08)) == 0.0


def test_the_roll_damping_follows_the_payload_as_the_dampers_do():
    # the tracker's damping ratio at the parameters' static spring loads is the parameters', and at
    # a quarter of them the dampers' time constants twice as long (section 5.6) over the springs' quarter
    # rate and the bars' unchanged stiffness (q four times the parameters', section 5.5)
    static = spring_constants(ROAD, tracker_settings(70.0, 2.25, 2.5e-7, 2.25e-6, 1e-4, 0.1).springs).static_spring_loads
    zeta = body_roll_damping_ratio(ROAD, static, damper_time_constants_at(ROAD, static, static))
    assert zeta == pytest.approx(0.055, abs=0.005)  # the laden road truck's, as its plant has it: 0.058
    quarter = (0.25 * static[0], 0.25 * static[1])
    weights = [load * l_s * l_s for load, l_s in zip(static, (ROAD.l_s_f, ROAD.l_s_r))]
    ratios = (ROAD.roll_stiffness_ratio_f, ROAD.roll_stiffness_ratio_r)
    stiffness = sum((1.0 + q) * w for q, w in zip(ratios, weights))
    stiffness_quarter = sum((0.25 + q) * w for q, w in zip(ratios, weights))
    assert body_roll_damping_ratio(ROAD, quarter, damper_time_constants_at(ROAD, quarter, static)) == pytest.approx(
        0.5 * zeta * stiffness / stiffness_quarter, rel=1e-12)


def test_the_regression_on_the_roll_mode_follows_the_roll_overshoot_that_a_y_alone_misses():
    # the springs' difference as the body's roll mode gives it (1.7 Hz, zeta 0.075: the road truck)
    # after a turn-in of a_y from 0 to 3 m/s2 in 0.5 s, repeated; D on 100 ms frames with 100 N of noise
    frequency, zeta, gain = 1.7, 0.075, -850.0
    times = np.arange(0.0, 40.0, STEP)
    phase = np.mod(times, 8.0)
    a_y = 3.0 * np.where(phase < 4.0, np.clip(phase / 0.5, 0.0, 1.0), np.clip((4.5 - phase) / 0.5, 0.0, 1.0))
    truth = gain * roll_responses(frequency, STEP, a_y, zeta)[:, 0]
    rng = np.random.default_rng(4)
    index = np.floor(times / FRAME + 1e-6).astype(int)
    noise = rng.normal(0.0, 100.0, index[-1] + 1)
    held = truth[(index * round(FRAME / STEP)).clip(max=len(times) - 1)] + noise[index]
    errors = {}
    for label, f in (("roll mode", frequency), ("a_y alone", 0.0)):
        y, filt = roll_responses(f, STEP, a_y, zeta)[:, 0], regression(noise=100.0, q_gain=1e-2, q_level=1e-1,
                                                                       q_rate=1e2)
        out = np.array([filt.step(STEP if k else 0.0, z, y[k]) for k, z in enumerate(held)])
        late = times > 16.0
        errors[label] = np.sqrt(np.mean((out[late] - truth[late]) ** 2))
    assert errors["roll mode"] < 40.0                 # N RMS, of 100 N per frame
    assert errors["a_y alone"] > 2.0 * errors["roll mode"]


def test_the_oscillator_step_is_the_trapezoidal_rule_in_closed_form():
    # (I - h A / 2)^-1 (I + h A / 2) and (I - h A / 2)^-1 (0, h) for A = [[0, 1], [-w^2, -2 zeta w]]
    for h, omega, zeta in ((0.01, 7.1, 0.27), (0.1, 10.7, 0.06), (1e3, 3.0, 0.0), (0.01, 0.0, 0.5)):
        A = np.array([[0.0, 1.0], [-omega * omega, -2.0 * zeta * omega]])
        inverse = np.linalg.inv(np.eye(2) - 0.5 * h * A)
        M, g = inverse @ (np.eye(2) + 0.5 * h * A), inverse @ np.array([0.0, h])
        m00, m01, m10, m11, g0, g1 = oscillator_step(h, omega, zeta)
        assert np.allclose([[m00, m01], [m10, m11]], M, rtol=1e-12, atol=1e-15)
        assert np.allclose([g0, g1], g, rtol=1e-12)  # times a_mean, the input's mean over the step


def steady_response(amplitude, frequency, omega, zeta, times):
    """The relative deflection e and its rate of e'' = a - w^2 e - 2 zeta w e' for a = amplitude sin(2 pi frequency
    t), in steady state (closed form)."""
    Omega = 2.0 * math.pi * frequency
    gain = amplitude / (omega * omega - Omega * Omega + 2j * zeta * omega * Omega)
    phasor = gain * np.exp(1j * (Omega * times - 0.5 * math.pi))  # sin = cos(. - pi/2)
    return phasor.real, (1j * Omega * phasor).real


def test_the_sum_follows_the_axles_heave_between_frames_and_gives_the_heave_dampers():
    # the front axle hopping at 8 Hz (10 m/s2) under a body at rest on springs at 1.13 Hz: the springs' sum
    # is S_0 + K e, e the relative deflection, on 100 ms frames that alias the 8 Hz; between the frames the
    # tracker takes e from the axle accelerometer, and the dampers' force tau K de/dt
    tracker = Tracker(ROAD, 70.0, 2.25, 2.5e-7, 2.25e-6, 1e-4, 0.1)
    heave_k = spring_stiffnesses(ROAD, SPRING_LOADS)[0]  # N/m, both front springs
    omega = 2.0 * math.pi * ROAD.spring_frequency_f
    zeta = math.pi * ROAD.spring_frequency_f * ROAD.damper_time_constant_f
    times = np.arange(0.0, 20.0, STEP)
    e, e_rate = steady_response(10.0, 8.0, omega, zeta, times)
    truth = SPRING_LOADS[0] + heave_k * e
    frame = np.floor(times / FRAME + 1e-6).astype(int) * round(FRAME / STEP)
    held = truth[frame]
    out, dampers = [], []
    for k, t in enumerate(times):
        springs, damper, _, _ = tracker.step(STEP if k else 0.0, (0.5 * held[k], 0.5 * held[k], 44000.0, 44000.0), 0.0,
                                          (10.0 * math.sin(2.0 * math.pi * 8.0 * t), 0.0, 0.0, 0.0), LOADS,
                                          SPRING_LOADS)
        out.append(springs[0] + springs[1])
        dampers.append(damper[0])
    late = times > 10.0
    rms = lambda x: float(np.sqrt(np.mean(np.square(x[late]))))
    amplitude = heave_k * np.max(np.abs(e))  # N, about 1.3 kN
    assert rms(held - truth) > 0.6 * amplitude
    assert rms(np.array(out) - truth) < 0.1 * amplitude  # measured 0.052: the trapezoidal rule at 12.5 steps a period
    damper_truth = ROAD.damper_time_constant_f * heave_k * e_rate
    assert rms(np.array(dampers) - damper_truth) < 0.05 * np.max(np.abs(damper_truth))


def coupled_heave_response(tracker, pitch_inertia, amplitude, frequency, times):
    """The spring-force changes (front, rear) [N] and the pitch acceleration [rad/s2, nose down positive] of a rigid
    body in heave and pitch on both axles' springs and dampers (section 5.7) when the front axle heaves at
    amplitude sin(2 pi frequency t) [m/s2] and the rear axle is at rest, in steady state (closed form): z_b'' = A (K + C d/dt)(z_a - z_b) at each axle, A the body's
    compliance at the axles, A_ii = 1 / m_s + d_i^2 / I_y, A_fr = 1 / m_s - d_f d_r / I_y."""
    heave_k = np.array(spring_stiffnesses(tracker.vehicle, SPRING_LOADS))
    taus = np.array(damper_time_constants_at(tracker.vehicle, SPRING_LOADS, tracker.constants.static_spring_loads))
    total = sum(SPRING_LOADS)
    m_s, d_f = total / GRAVITY, ROAD.wheelbase * SPRING_LOADS[1] / total
    d_r = ROAD.wheelbase - d_f
    A = np.array([[1.0 / m_s + d_f * d_f / pitch_inertia, 1.0 / m_s - d_f * d_r / pitch_inertia],
                  [1.0 / m_s - d_f * d_r / pitch_inertia, 1.0 / m_s + d_r * d_r / pitch_inertia]])
    W = 2.0 * math.pi * frequency
    springs = np.diag(heave_k * (1.0 + 1j * W * taus))
    axles = np.array([amplitude / -(W * W), 0.0])  # the axles' displacement phasors
    body = np.linalg.solve(-W * W * np.eye(2) + A @ springs, A @ springs @ axles)
    phasor = np.exp(1j * (W * times[:, None] - 0.5 * math.pi))  # sin = cos(. - pi/2)
    pitch = -W * W * (body[1] - body[0]) / ROAD.wheelbase * phasor[:, 0]  # rad/s2, nose down: the rear rises
    return ((axles - body)[None, :] * phasor).real * heave_k[None, :], pitch.real


def test_the_sums_follow_the_bodys_heave_and_pitch_on_both_axles():
    # the front axle heaving at 2 Hz (3 m/s2), the rear one at rest, under a body whose pitch inertia is a third of
    # m_s d_f d_r (dynamic index 0.31, the empty road truck's 0.43 is near): the rear springs move only because the
    # body pitches. With the body's pitch inertia the tracker gives both axles' sums between the 100 ms frames in
    # closed form (measured 0.027 and 0.029 of the amplitude); with each axle's springs carrying a body of their own
    # (I_y_s 0, section 5.6) the rear is worse than the held frames (0.64 against 0.46). The body's pitch
    # acceleration the same states give is the closed form's within 0.1 of its swing (measured 0.029); without
    # the pitch inertia there is none
    pitch_inertia, amplitude, frequency = 3.0e4, 3.0, 2.0
    times = np.arange(0.0, 20.0, STEP)
    errors, pitch_errors = {}, {}
    for inertia in (pitch_inertia, 0.0):
        tracker = Tracker(ROAD, 70.0, 2.25, 2.5e-7, 2.25e-6, 1e-4, 0.1)
        changes, pitch_truth = coupled_heave_response(tracker, pitch_inertia, amplitude, frequency, times)
        truth = np.array(SPRING_LOADS)[None, :] + changes
        frame = np.floor(times / FRAME + 1e-6).astype(int) * round(FRAME / STEP)
        held = truth[frame]
        out, pitch = [], []
        for k, t in enumerate(times):
            springs, _, _, pitch_acceleration = tracker.step(
                STEP if k else 0.0, tuple(np.repeat(0.5 * held[k], 2)), 0.0,
                (amplitude * math.sin(2.0 * math.pi * frequency * t), 0.0, 0.0, 0.0), LOADS, SPRING_LOADS, inertia)
            out.append((springs[0] + springs[1], springs[2] + springs[3]))
            pitch.append(pitch_acceleration)
        late = times > 10.0
        swing = np.max(np.abs(truth[late] - np.array(SPRING_LOADS)), axis=0)
        rms = lambda x: np.sqrt(np.mean(np.square(x[late]), axis=0)) / swing
        errors[inertia] = rms(np.array(out) - truth)
        pitch_errors[inertia] = (np.sqrt(np.mean(np.square((np.array(pitch) - pitch_truth)[late])))
                                 / np.max(np.abs(pitch_truth[late])))
        if inertia == 0.0:
            assert not any(pitch)
    assert np.all(errors[pitch_inertia] < 0.1), errors
    assert errors[0.0][1] > rms(held - truth)[1] > 0.3, errors
    assert pitch_errors[pitch_inertia] < 0.1, pitch_errors


def roll_mode_setup():
    """The road truck's tracker at its static loads, the springs' roll stiffness kappa (front, rear) [N/rad], the
    body's roll mode w [rad/s] and zeta [-], and 30 s of 10 ms steps [s]."""
    tracker = Tracker(ROAD, 70.0, 2.25, 2.5e-7, 2.25e-6, 1e-4, 0.1)
    heave_k = spring_stiffnesses(ROAD, SPRING_LOADS)
    roll_k = (heave_k[0] * ROAD.l_s_f, heave_k[1] * ROAD.l_s_r)  # N/rad
    omega = 2.0 * math.pi * ROAD.body_roll_frequency
    zeta = body_roll_damping_ratio(ROAD, SPRING_LOADS,
                                   damper_time_constants_at(ROAD, SPRING_LOADS, tracker.constants.static_spring_loads))
    return tracker, roll_k, omega, zeta, np.arange(0.0, 30.0, STEP)


def test_the_roll_modes_give_the_bodys_roll_acceleration():
    # both axles rolling at 1.5 Hz (2 rad/s2), near the body's roll mode (1.7 Hz): the springs' differences are
    # k e of the relative roll e, and the body's roll acceleration w^2 e + 2 zeta w de/dt (section 5.6)
    tracker, roll_k, omega, zeta, times = roll_mode_setup()
    e, e_rate = steady_response(2.0, 1.5, omega, zeta, times)
    body = omega * omega * e + 2.0 * zeta * omega * e_rate  # rad/s2
    frame = np.floor(times / FRAME + 1e-6).astype(int) * round(FRAME / STEP)
    out = []
    for k, t in enumerate(times):
        a_phi = 2.0 * math.sin(2.0 * math.pi * 1.5 * t)
        d_f, d_r = roll_k[0] * e[frame[k]], roll_k[1] * e[frame[k]]
        _, _, roll_acceleration, _ = tracker.step(STEP if k else 0.0, (30000.0 + 0.5 * d_f, 30000.0 - 0.5 * d_f,
                                                                    48000.0 + 0.5 * d_r, 48000.0 - 0.5 * d_r), 0.0,
                                               (0.0, 0.0, a_phi, a_phi), LOADS, SPRING_LOADS)
        out.append(roll_acceleration)
    late = times > 15.0
    error = np.sqrt(np.mean(np.square(np.array(out)[late] - body[late])))
    assert np.max(np.abs(body)) > 2.0            # rad/s2: the mode amplifies the axles' roll
    assert error < 0.05 * np.max(np.abs(body))


def test_the_body_rolling_with_the_lateral_acceleration_gives_its_roll_acceleration():
    # a slalom at 0.8 Hz (2 m/s2) on axles that do not roll: the body rolls 0.01 rad per m/s2 of the roll mode's y,
    # so both springs' differences are kappa 0.01 y; the filters learn the gains G = kappa 0.01 from the frames, and
    # the body's roll acceleration is -(G / kappa) d2y/dt2 (section 5.7), none of it from the axles' roll modes
    tracker, roll_k, omega, zeta, times = roll_mode_setup()
    a_y = 2.0 * np.sin(2.0 * math.pi * 0.8 * times)
    y, y_rate = steady_response(omega * omega * 2.0, 0.8, omega, zeta, times)  # y'' = w^2 (a_y - y) - 2 zeta w y'
    roll_per_y = 0.01  # rad/(m/s2)
    truth = -roll_per_y * (omega * omega * (a_y - y) - 2.0 * zeta * omega * y_rate)  # rad/s2
    frame = np.floor(times / FRAME + 1e-6).astype(int) * round(FRAME / STEP)
    out = []
    for k, t in enumerate(times):
        d_f, d_r = roll_k[0] * roll_per_y * y[frame[k]], roll_k[1] * roll_per_y * y[frame[k]]
        _, _, roll_acceleration, _ = tracker.step(STEP if k else 0.0, (30000.0 + 0.5 * d_f, 30000.0 - 0.5 * d_f,
                                                                    48000.0 + 0.5 * d_r, 48000.0 - 0.5 * d_r),
                                               float(a_y[k]), (0.0, 0.0, 0.0, 0.0), LOADS, SPRING_LOADS)
        out.append(roll_acceleration)
    late = times > 15.0
    error = np.sqrt(np.mean(np.square(np.array(out)[late] - truth[late])))
    assert np.max(np.abs(truth)) > 0.2           # rad/s2
    assert error < 0.1 * np.max(np.abs(truth)), (error, np.max(np.abs(truth)))
    gains = [tracker.state.body_differences[axle].x[2] / (roll_k[axle] * roll_per_y) for axle in (0, 1)]
    assert np.allclose(gains, 1.0, atol=0.05), gains


def test_the_mode_noise_grows_with_what_the_mode_does_not_take_as_input():
    # q = (eps_a^2 <a^2> + eps_b^2 <b^2>) / w on e'' (section 5.7): with a and b constant their running mean squares
    # are a^2 and b^2, and one prediction (a held frame) adds q_b h^3/3, q_b h^2/2, q_b h to P_ee, P_ee', P_e'e',
    # q_b = eps_b^2 b^2 / w, beside what the same filter predicts without b
    def predicted(unmodelled):
        f = ModeFilterState()  # noise 1, hold_max 0.1, eps_a 0.3, eps_b 0.5, no outlier limit
        for h in (0.0, STEP):  # the first sample, then a held frame: predicted only
            f, _ = spring_difference_step(f, h, 100.0, 2.0, 5e4, 10.0, 0.1, 0.0, unmodelled, 1.0, 1.0, 1.0,
                                          (1.0, 1.0, 1.0), 1.0, 0.1, math.inf, 0.3, 0.5)
        return f
    with_b, without_b = predicted(4.0), predicted(0.0)
    q_b = 0.5 ** 2 * 4.0 ** 2 / 10.0  # rad2/s3
    assert with_b.unmodelled_mean_square == 16.0 and without_b.mean_square == with_b.mean_square == 4.0
    assert with_b.P[0] - without_b.P[0] == pytest.approx(q_b * STEP ** 3 / 3.0, rel=1e-6)
    assert with_b.P[1] - without_b.P[1] == pytest.approx(q_b * STEP ** 2 / 2.0, rel=1e-6)
    assert with_b.P[5] - without_b.P[5] == pytest.approx(q_b * STEP, rel=1e-9)
    assert with_b.x == without_b.x  # the noise changes the gains, not the prediction


def test_the_spring_forces_follow_the_axles_roll_between_noisy_frames():
    # a rough road under a body on its springs: both axles rolling at 1.3, 4.1 and 11 Hz (0.3, 1 and 3 rad/s2), the
    # springs' differences kappa e on 100 ms frames with 100 N of noise per spring (141 N on a difference). The
    # spring forces' roll filter trusts the measured roll between frames (FORCE_ROLL_INPUT_ERROR) and is nearer
    # the truth than the noise of a frame; the body's filter, which follows the frames, is not (section 5.7)
    tracker, roll_k, omega, zeta, times = roll_mode_setup()
    parts = ((0.3, 1.3), (1.0, 4.1), (3.0, 11.0))  # rad/s2, Hz
    e = sum(steady_response(amplitude, frequency, omega, zeta, times)[0] for amplitude, frequency in parts)
    a_phi = sum(amplitude * np.sin(2.0 * math.pi * frequency * times) for amplitude, frequency in parts)
    frame = np.floor(times / FRAME + 1e-6).astype(int)
    noise = np.random.default_rng(7).normal(0.0, 100.0, (frame[-1] + 1, 4))  # N
    forces, body = [], []
    for k in range(times.size):
        d_f, d_r = roll_k[0] * e[frame[k] * 10], roll_k[1] * e[frame[k] * 10]
        n = noise[frame[k]]
        out = tracked(tracker, STEP if k else 0.0, (30000.0 + 0.5 * d_f + n[0], 30000.0 - 0.5 * d_f + n[1],
                                                    48000.0 + 0.5 * d_r + n[2], 48000.0 - 0.5 * d_r + n[3]),
                      axles=(0.0, 0.0, a_phi[k], a_phi[k]))
        forces.append(out[2] - out[3])
        body.append(mode_value(tracker.state.body_differences[1], roll_k[1], (0.0, 1.0)))
    late = times > 10.0
    truth = roll_k[1] * e[late]  # N, the rear difference

    def rms(x):
        return float(np.sqrt(np.mean(np.square(np.asarray(x)[late] - truth))))
    assert np.sqrt(np.mean(np.square(truth))) > 1000.0  # N: the roll is well above the frames' noise
    assert rms(forces) < 100.0 * math.sqrt(2.0), rms(forces)
    assert rms(forces) < 0.7 * rms(body), (rms(forces), rms(body))


def test_without_spring_frequencies_the_axle_accelerometers_change_nothing():
    # spring_frequency 0: the modes are off, the filters are the sum's constant-jerk model and D = G y + r, bit for bit
    vehicle = dataclasses.replace(ROAD, spring_frequency_f=0.0, spring_frequency_r=0.0)
    rng = np.random.default_rng(5)
    springs = 30000.0 + 500.0 * rng.standard_normal((300, 4))
    axles = 20.0 * rng.standard_normal((300, 4))
    results = []
    for accelerations in (np.zeros_like(axles), axles):
        tracker = Tracker(vehicle, 70.0, 2.25, 2.5e-7, 2.25e-6, 1e-4, 0.1)
        results.append([tracker.step(STEP if k else 0.0, tuple(springs[k // 10 * 10]), 0.5, tuple(a), LOADS,
                                     SPRING_LOADS) for k, a in enumerate(accelerations)])
    assert results[0] == results[1]
    assert all(r[1][:2] == (0.0, 0.0) and r[2] == 0.0 for r in results[1])  # no heave dampers, no roll acceleration
