"""Closed-form checks of the gain rule (method section 4.4), the Kalman differentiator (4.5),
the payload adaptation (5.5) and the plant's payload (9.1)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from truck_contact_forces import ContactForceEstimator, ObserverSettings
from truck_contact_forces.observers import KalmanDifferentiatorState, kalman_differentiator_step
from truck_contact_forces.payload import (PayloadState, payload_lever, payload_pitch_inertia, payload_start,
                                          payload_update, static_spring_loads)
from truck_contact_forces.springs import roll_frequency, spring_constants
from truck_contract.constants import GRAVITY
from truck_contract.parameter_fields import ParameterError
from truck_contract.signals import INPUT_NAMES
from truck_contract.vehicle import load_vehicle_parameters
from truck_contract.vehicle_model import payload_changed_body
from truck_plant.parameters import load_truck, with_payload

ROAD = load_vehicle_parameters("road_truck_18t")


class Differentiator:
    """`kalman_differentiator_step` with its q, noise and hold_max; `state` its `KalmanDifferentiatorState` after
    the last sample."""

    def __init__(self, q, noise, hold_max):
        self.q, self.noise, self.hold_max = q, noise, hold_max
        self.state = KalmanDifferentiatorState()

    def step(self, h, z):
        self.state, estimate = kalman_differentiator_step(self.state, h, z, self.q, self.noise, self.hold_max)
        return estimate


def adaptation_settings(time_constant, a_x_max):
    """The payload adaptation's settings: its averaging time constant [s] and the steady-driving bound [m/s2]."""
    return ObserverSettings.from_values(payload_time_constant=time_constant, payload_a_x_max=a_x_max)


# -- 4.4 gains from the signal bounds ------------------------------------------------------------

def test_a_gain_left_at_zero_follows_levants_rule_and_a_set_gain_is_kept():
    settings = ObserverSettings.from_values(L_r=4.0, L_wf=25.0, L_wr=100.0, alpha_wr=7.0)
    assert settings.gains.alpha == (1.1 * 4.0, 1.1 * 25.0, 7.0)
    assert settings.gains.lambda_ == (1.5 * 2.0, 1.5 * 5.0, 1.5 * 10.0)
    defaults = ObserverSettings()
    assert defaults.gains.L == (2.0, 30.0, 30.0)


@pytest.mark.parametrize("value", [1e-4, -1.0])
def test_a_gain_between_zero_and_its_minimum_is_refused_with_the_rule_named(value):
    with pytest.raises(ParameterError, match=r"'alpha_r' = .* must be 0 \(1.1 L_r, Levant's rule\) or >= 0.001"):
        ObserverSettings.from_values(alpha_r=value)


# -- 4.5 the Kalman differentiator ---------------------------------------------------------------

def test_kalman_differentiator_is_exact_on_a_quadratic_without_noise():
    # x = 0.3 + 0.2 t + 0.5 t^2: its model (constant second derivative) holds, so the filter's
    # estimate of dx/dt converges to 0.2 + t whatever the small noise level it assumes
    kf = Differentiator(q=1.0, noise=1e-4, hold_max=0.1)
    h = 0.01
    for k in range(1001):
        t = k * h
        estimate = kf.step(h, 0.3 + 0.2 * t + 0.5 * t * t)
    assert estimate == pytest.approx(0.2 + 10.0, abs=1e-6)
    assert kf.state.x[2] == pytest.approx(1.0, abs=1e-6)


def test_kalman_differentiator_filters_white_noise_by_its_noise_level():
    rng = np.random.default_rng(3)
    h, n, sigma = 0.01, 4000, 0.002
    t = np.arange(n) * h
    truth = 0.1 * np.sin(2 * math.pi * 0.5 * t)
    derivative = 0.1 * 2 * math.pi * 0.5 * np.cos(2 * math.pi * 0.5 * t)
    measured = truth + sigma * rng.standard_normal(n)
    kf = Differentiator(q=1.0, noise=sigma, hold_max=0.1)
    estimates = np.array([kf.step(h, z) for z in measured])
    raw = np.diff(measured) / h  # a backward difference: noise sqrt(2) sigma / h = 0.28 rad/s2
    rms = lambda e: float(np.sqrt(np.mean(e[500:] ** 2)))
    assert rms(estimates - derivative) < 0.03 < 0.2 < rms(raw - derivative[1:])


def test_a_held_frame_is_predicted_not_measured_until_hold_max():
    kf = Differentiator(q=1.0, noise=0.002, hold_max=0.025)
    h = 0.01
    for k in range(200):  # a ramp of slope 0.5: the filter has learnt it
        kf.step(h, 0.5 * k * h)
    value = kf.state.last_measurement
    before = kf.step(h, value)  # the frame is held: prediction only, the slope estimate stays
    assert before == pytest.approx(0.5, rel=1e-3)
    kf.step(h, value)
    after_hold_max = kf.step(h, value)  # 0.03 s > hold_max: the constant value is measured
    assert after_hold_max < 0.45


def test_observer_4_without_the_wheel_model_is_the_yaw_kalman_filter_and_super_twisting_wheels():
    rng = np.random.default_rng(0)
    times = np.arange(300) * 0.01
    inputs = np.zeros((times.size, len(INPUT_NAMES)))
    inputs[:, INPUT_NAMES.index("yaw_rate")] = 0.05 * times + 0.002 * rng.standard_normal(times.size)
    inputs[:, INPUT_NAMES.index("omega_f")] = 40.0 + 2.0 * times
    inputs[:, INPUT_NAMES.index("omega_r")] = 40.0 + 2.0 * times
    for name in ("F_s_fl", "F_s_fr", "F_s_rl", "F_s_rr"):
        inputs[:, INPUT_NAMES.index(name)] = 3e4
    settings = ObserverSettings.from_values(observer=4, yaw_model=False, wheel_model=False)  # the models: test_yaw_model.py,
    # test_wheel_model.py
    four = ContactForceEstimator(ROAD, settings).run(times, inputs)
    two = ContactForceEstimator(ROAD, ObserverSettings.from_values(observer=2)).run(times, inputs)
    np.testing.assert_array_equal(four["omega_f_dot_est"], two["omega_f_dot_est"])
    kf = Differentiator(settings.kalman.q_r, 0.002, 0.1)
    steps = np.diff(times, prepend=times[0])  # the estimator's h: the time since the previous sample
    np.testing.assert_allclose(four["yaw_acceleration_est"],
                               [kf.step(h, z) for h, z in zip(steps, inputs[:, INPUT_NAMES.index("yaw_rate")])],
                               rtol=0, atol=1e-12)


# -- 5.5 payload adaptation, 9.1 the plant's payload ---------------------------------------------

def test_removing_a_payload_is_the_exact_inverse_of_adding_it():
    m, l_f, I_z = payload_changed_body(10000.0, 2.1, 6.0e4, 8000.0, 4.25, 1.9)
    assert m == 18000.0 and l_f == pytest.approx((10000 * 2.1 + 8000 * 4.25) / 18000)
    # parallel axis: about the new CG, the empty body at 2.1 m and the payload at 4.25 m
    expected = 6.0e4 + 10000 * (2.1 - l_f) ** 2 + 8000 * (1.9 ** 2 + (4.25 - l_f) ** 2)
    assert I_z == pytest.approx(expected, rel=1e-12)
    back = payload_changed_body(m, l_f, I_z, -8000.0, 4.25, 1.9)
    assert back == pytest.approx((10000.0, 2.1, 6.0e4), rel=1e-12)


def test_the_plant_empty_and_laden_are_one_payload_apart():
    laden = load_truck("road_truck_18t")
    empty = with_payload(laden, 0.0)
    assert with_payload(laden, 1.0) is laden
    assert empty.vehicle.m == pytest.approx(laden.vehicle.m - laden.plant.payload)
    # the CG moves forward: the payload sat behind it
    assert empty.vehicle.l_f < laden.vehicle.l_f and empty.vehicle.wheelbase == pytest.approx(laden.vehicle.wheelbase)
    shifted = with_payload(laden, 1.0, 0.5)
    assert shifted.vehicle.m == pytest.approx(laden.vehicle.m)
    assert shifted.vehicle.l_f == pytest.approx(laden.vehicle.l_f + laden.plant.payload * 0.5 / laden.vehicle.m)


def test_the_plants_dampers_follow_the_vehicle_sets_time_constant_and_the_payload():
    # c_s = tau k_s laden; levelled to another load the springs' rate goes with it, the damping
    # with its square root, and the vehicle set's tau = c_s / k_s with them
    laden = load_truck("mining_truck_76t")
    empty = with_payload(laden, 0.0)
    assert laden.damping == (laden.vehicle.damper_time_constant_f * laden.plant.k_s_f,
                             laden.vehicle.damper_time_constant_r * laden.plant.k_s_r)
    for axle, k_s in enumerate(("k_s_f", "k_s_r")):
        ratio = getattr(empty.plant, k_s) / getattr(laden.plant, k_s)
        assert empty.damping[axle] == pytest.approx(laden.damping[axle] * math.sqrt(ratio), rel=1e-12)


def _static_springs(vehicle):
    front, rear = (2.0 * load for load in vehicle.static_wheel_loads())
    return front - vehicle.m_a_f * GRAVITY, rear - vehicle.m_a_r * GRAVITY


def test_the_adaptation_recovers_the_empty_truck_from_its_static_spring_forces():
    empty = with_payload(load_truck("road_truck_18t"), 0.0).vehicle
    front, rear = _static_springs(empty)
    settings = adaptation_settings(time_constant=5.0, a_x_max=0.5)
    start = payload_start(ROAD)
    assert (start.m, start.l_f, start.I_z) == (ROAD.m, ROAD.l_f, ROAD.I_z)  # the parameters first
    adaptation = payload_update(start, 0.01, 0.0, front, rear, ROAD, settings.payload)  # the first steady sample: whole
    assert isinstance(adaptation, PayloadState)
    assert adaptation.m == pytest.approx(empty.m, rel=1e-12)
    assert adaptation.l_f == pytest.approx(empty.l_f, rel=1e-12)
    assert adaptation.l_r == pytest.approx(empty.l_r, rel=1e-12)
    # the payload's position and gyration radius are those the plant used: I_z exactly
    assert adaptation.I_z == pytest.approx(empty.I_z, rel=1e-9)
    # and the sprung body's pitch inertia changes as I_z does (section 5.7), the plant's rule
    assert payload_pitch_inertia(adaptation, ROAD) == pytest.approx(empty.I_y_s, rel=1e-9)
    no_pitch = dataclasses.replace(ROAD, I_y_s=0.0)
    assert payload_pitch_inertia(payload_start(no_pitch), no_pitch) == 0.0  # left out
    # the sprung CG's lever above the roll axis moves with the payload at payload_roll_lever (section 5.5)
    assert payload_lever(adaptation, ROAD) == pytest.approx(empty.roll_lever, rel=0.01)
    assert payload_lever(start, ROAD) == ROAD.roll_lever  # nothing weighed yet


@pytest.mark.parametrize("truck", ["road_truck_18t", "mining_truck_76t"])
@pytest.mark.parametrize("parameters_laden", [True, False])
def test_the_bodys_roll_frequency_follows_the_weighed_payload(truck, parameters_laden):
    """Section 5.5: one payload state's set weighing the other's static springs gives the other's roll frequency (the
    plant's, sqrt((K - m_s g h_s) / I), method 9.2), within the roll lever's 1 %; the set's own at its own loads."""
    laden, empty = (with_payload(load_truck(truck), share).vehicle for share in (1.0, 0.0))
    parameters, truth = (laden, empty) if parameters_laden else (empty, laden)
    settings = ObserverSettings.from_values(noise_F_s=70.0, q_F_s_sum=1.0, q_F_s_gain=1.0, q_F_s_level=1.0, q_F_s_rate=1.0,
                                hold_max=0.1, payload_time_constant=5.0, payload_a_x_max=0.5)
    constants = spring_constants(parameters, settings.springs)  # what the spring tracking takes the roll frequency from
    adaptation = payload_update(payload_start(parameters), 0.01, 0.0, *_static_springs(truth), parameters, settings.payload)
    weighed = (adaptation.spring_front, adaptation.spring_rear)
    frequency = roll_frequency(parameters, weighed, payload_lever(adaptation, parameters), constants=constants)
    assert frequency == pytest.approx(truth.body_roll_frequency, rel=0.005)
    assert abs(frequency / parameters.body_roll_frequency - 1.0) > 0.01  # the payloads' frequencies differ
    assert roll_frequency(parameters, weighed, payload_lever(adaptation, parameters)) == frequency  # the same uncached
    assert constants.static_spring_loads == static_spring_loads(parameters)
    assert roll_frequency(parameters, constants.static_spring_loads, parameters.roll_lever,
                          constants=constants) == parameters.body_roll_frequency


def test_the_adaptation_averages_only_while_the_truck_drives_steadily():
    settings = adaptation_settings(time_constant=1.0, a_x_max=0.5)
    adaptation = payload_start(ROAD)
    front, rear = _static_springs(ROAD)

    def update(b, a_x, spring_front, spring_rear):
        return payload_update(b, 0.01, a_x, spring_front, spring_rear, ROAD, settings.payload)
    adaptation = update(adaptation, 2.0, 0.5 * front, 0.5 * rear)  # braking: not read
    assert adaptation.m == ROAD.m
    adaptation = update(adaptation, 0.0, -1.0, rear)  # a spring pulling: not a truck's
    adaptation = update(adaptation, 0.0, 100.0 * front, 100.0 * rear)  # 100 times the weight: not used
    assert adaptation.m == ROAD.m and adaptation.averaged_time == 0.0
    assert adaptation == payload_start(ROAD)  # none of the three changed anything
    for _ in range(300):  # 3 s of the laden truck's springs, then one sample 10 % lighter
        adaptation = update(adaptation, 0.1, front, rear)
    adaptation = update(adaptation, 0.1, 0.9 * front, 0.9 * rear)
    sprung_weight = front + rear
    expected = ROAD.m - 0.1 * sprung_weight * 0.01 / 1.0 / GRAVITY  # weight h / T with T = the time constant
    assert adaptation.m == pytest.approx(expected, rel=1e-9)


def test_the_adaptation_is_off_when_asked_and_its_outputs_are_then_the_parameters():
    times = np.arange(50) * 0.01
    inputs = np.zeros((times.size, len(INPUT_NAMES)))
    inputs[:, INPUT_NAMES.index("omega_f")] = inputs[:, INPUT_NAMES.index("omega_r")] = 40.0
    for name in ("F_s_fl", "F_s_fr", "F_s_rl", "F_s_rr"):
        inputs[:, INPUT_NAMES.index(name)] = 2e4
    on = ContactForceEstimator(ROAD, ObserverSettings()).run(times, inputs)
    off = ContactForceEstimator(ROAD, ObserverSettings.from_values(payload_adaptation=False)).run(times, inputs)
    assert (off["m_est"] == ROAD.m).all() and (off["I_z_est"] == ROAD.I_z).all() and (off["l_f_est"] == ROAD.l_f).all()
    assert on["m_est"][-1] == pytest.approx(4 * 2e4 / GRAVITY + ROAD.m_a_f + ROAD.m_a_r)
    assert on["l_f_est"][-1] == pytest.approx(ROAD.wheelbase * (4e4 + ROAD.m_a_r * GRAVITY)
                                              / (8e4 + (ROAD.m_a_f + ROAD.m_a_r) * GRAVITY))
