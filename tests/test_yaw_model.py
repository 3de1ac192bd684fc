"""The single-track yaw filter (docs/method.md section 4.6) on closed-form cases."""

import math

import numpy as np
import pytest

from truck_contact_forces.observers import KalmanDifferentiator
from truck_contact_forces.yaw_model import MODEL_MIN_SPEED, SingleTrackYawFilter

WHEELBASE = 5.0          # m
RELAXATION_LENGTH = 1.0  # m
STEP = 0.01              # s, the VDC2 frame
NOISE = 0.002            # rad/s, the yaw-rate sensor's


def make_filter(model: bool = True, q: float = 3.0) -> SingleTrackYawFilter:
    return SingleTrackYawFilter(q, NOISE, 0.1, model, noise_model=0.01, q_slip=0.1, q_a_y=1e-4, q_bias=1e-4,
                                wheelbase=WHEELBASE, relaxation_length=RELAXATION_LENGTH)


def single_track_truck(weights=(0.5, 12.0, 0.02), speed=15.0, duration=30.0, seed=1):
    """A yaw rate that obeys section 4.6's relation exactly, integrated at 1 ms, sampled every 10 ms.

    Steering: a sum of sines (0.2-1 Hz, 0.03 rad); a_y = v r + a slow side wind (so that it is not
    a function of r alone). Returns times [s], yaw rate (noisy) [rad/s], delta [rad], a_y [m/s2],
    true dr/dt [rad/s2] at the samples.
    """
    w_kinematic, w_relaxed, w_a_y = weights
    fine = 0.001
    n = int(round(duration / fine))
    r = relaxed = 0.0
    rows = []
    for k in range(n + 1):
        t = k * fine
        delta = 0.03 * (math.sin(2 * math.pi * 0.2 * t) + 0.5 * math.sin(2 * math.pi * 0.7 * t + 1.0)
                        + 0.3 * math.sin(2 * math.pi * 1.1 * t + 2.0))
        a_y = speed * r + 0.3 * math.sin(2 * math.pi * 0.05 * t)
        slip = delta - WHEELBASE * r / speed
        yaw_acc = w_kinematic * slip + w_relaxed * relaxed - w_a_y * a_y
        if k % 10 == 0:
            rows.append((t, r, delta, a_y, yaw_acc))
        r += fine * yaw_acc
        relaxed += fine * speed / RELAXATION_LENGTH * (slip - relaxed)
    t, r, delta, a_y, yaw_acc = map(np.array, zip(*rows))
    noisy = r + np.random.default_rng(seed).normal(0.0, NOISE, r.size)
    return t, noisy, delta, a_y, yaw_acc


def run(filt, t, r, delta, a_y, speed):
    out, previous = [], t[0]
    for tk, rk, dk, ak in zip(t, r, delta, a_y):
        out.append(filt.step(tk - previous, rk, dk, ak, speed))
        previous = tk
    return np.array(out)


def test_without_the_model_it_is_the_constant_jerk_differentiator():
    """yaw_model off: the first three states are section 4.5's filter (same arithmetic up to round-off)."""
    t, r, delta, a_y, _ = single_track_truck(duration=5.0)
    reference = KalmanDifferentiator(3.0, NOISE, 0.1)
    expected = [reference.step(h, z) for h, z in zip(np.diff(t, prepend=t[0]), r)]
    np.testing.assert_allclose(run(make_filter(model=False), t, r, delta, a_y, 15.0), expected, rtol=0, atol=1e-12)


def test_the_model_learns_its_weights_and_cuts_the_error():
    """On a truck that obeys the relation, the weights converge and dr/dt is several times better
    than the differentiator's alone."""
    weights = (0.5, 12.0, 0.02)
    t, r, delta, a_y, truth = single_track_truck(weights)
    with_model = make_filter()
    estimate = run(with_model, t, r, delta, a_y, 15.0)
    alone = run(make_filter(model=False), t, r, delta, a_y, 15.0)
    late = t > 10.0
    error_model = np.sqrt(np.mean((estimate[late] - truth[late]) ** 2))
    error_alone = np.sqrt(np.mean((alone[late] - truth[late]) ** 2))
    assert error_model < error_alone / 3.0, (error_model, error_alone)
    w_kinematic, w_relaxed, w_a_y, offset = with_model.x[3:]
    # the discrete relaxation (exponential over each frame) is not the 1 ms Euler one exactly
    assert w_kinematic + w_relaxed == pytest.approx(sum(weights[:2]), rel=0.05)
    assert w_a_y == pytest.approx(weights[2], abs=0.01)
    assert abs(offset) < 0.01  # rad/s2


def test_a_steering_offset_is_learnt_as_the_model_offset():
    """A 0.5 deg offset of the steering angle adds (w_kinematic + w_relaxed) 0.0087 rad to the
    relation: the offset state takes it, and dr/dt stays as good as without the offset."""
    weights, bias = (0.5, 12.0, 0.02), math.radians(0.5)
    t, r, delta, a_y, truth = single_track_truck(weights)
    with_model = make_filter()
    estimate = run(with_model, t, r, delta + bias, a_y, 15.0)
    unbiased = run(make_filter(), t, r, delta, a_y, 15.0)
    late = t > 10.0
    error_biased = np.sqrt(np.mean((estimate[late] - truth[late]) ** 2))
    error_unbiased = np.sqrt(np.mean((unbiased[late] - truth[late]) ** 2))
    assert error_biased < 1.5 * error_unbiased, (error_biased, error_unbiased)
    assert with_model.x[6] == pytest.approx(-sum(weights[:2]) * bias, rel=0.15)  # dr/dt = w . regressors + b


def test_below_the_minimum_speed_the_model_is_not_used():
    t, r, delta, a_y, _ = single_track_truck(duration=5.0)
    slow = 0.99 * MODEL_MIN_SPEED
    np.testing.assert_array_equal(run(make_filter(), t, r, delta, a_y, slow),
                                  run(make_filter(model=False), t, r, delta, a_y, slow))


def test_a_held_frame_is_predicted_over_model_and_all():
    """A repeated yaw rate within hold_max is no measurement: the filter predicts, whatever delta does."""
    filt = make_filter()
    t, r, delta, a_y, _ = single_track_truck(duration=2.0)
    run(filt, t, r, delta, a_y, 15.0)
    state = filt.get_state()
    held = filt.step(STEP, filt.last_measurement, 0.3, 2.0, 15.0)
    x1, x2 = state[1][1], state[1][2]
    assert held == pytest.approx(x1 + STEP * x2, rel=0, abs=1e-15)
    assert filt.x[3:] == list(state[1][3:])  # weights and offset untouched


def test_state_round_trip_continues_identically():
    t, r, delta, a_y, _ = single_track_truck(duration=3.0)
    filt = make_filter()
    run(filt, t[:150], r[:150], delta[:150], a_y[:150], 15.0)
    state = filt.get_state()
    first = run(filt, t[149:], r[149:], delta[149:], a_y[149:], 15.0)
    filt.reset()
    filt.set_state(state)
    np.testing.assert_array_equal(run(filt, t[149:], r[149:], delta[149:], a_y[149:], 15.0), first)


def test_covariance_stays_symmetric_and_positive():
    t, r, delta, a_y, _ = single_track_truck(duration=10.0)
    filt = make_filter()
    run(filt, t, r, delta, a_y, 15.0)
    P = np.array(filt.P).reshape(7, 7)
    assert np.array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0.0


def test_settings_must_be_positive():
    with pytest.raises(ValueError, match="must be > 0"):
        SingleTrackYawFilter(3.0, NOISE, 0.1, True, noise_model=0.0, q_slip=0.1, q_a_y=1e-4, q_bias=1e-4,
                             wheelbase=WHEELBASE, relaxation_length=RELAXATION_LENGTH)
