"""The single-track yaw filter (docs/method.md section 4.6) on closed-form cases.

The filter is `yaw_model.yaw_filter_step` on a `YawFilterState`; its settings come from an
`ObserverSettings`, the wheelbase (l_f + l_r) and the relaxation length (RELAXATION_RADII mean wheel
radii) from the vehicle.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from truck_contact_forces.kalman import packed_index
from truck_contact_forces.observers import KalmanDifferentiatorState, kalman_differentiator_step
from truck_contact_forces.settings import ObserverSettings
from truck_contact_forces.tuning import RELAXATION_RADII, YAW_MODEL_MIN_SPEED
from truck_contact_forces.yaw_model import STATE_COUNT, YawFilterState, yaw_filter_step
from truck_contract.parameter_fields import ParameterError
from truck_contract.state_vector import flatten, unflatten

WHEELBASE = 5.0          # m
RELAXATION_LENGTH = 1.0  # m
STEP = 0.01              # s, the VDC2 frame
NOISE = 0.002            # rad/s, the yaw-rate sensor's
# what the filter reads of a vehicle: l_f + l_r = WHEELBASE, RELAXATION_RADII mean wheel radii = RELAXATION_LENGTH
VEHICLE = SimpleNamespace(l_f=2.0, l_r=WHEELBASE - 2.0, r_w_f=RELAXATION_LENGTH / RELAXATION_RADII,
                          r_w_r=RELAXATION_LENGTH / RELAXATION_RADII)


def settings(model: bool = True, q: float = 3.0, **changes) -> ObserverSettings:
    options = dict(q_r=q, noise_r=NOISE, hold_max=0.1, yaw_model=model, noise_yaw_model=0.01, q_yaw_model_slip=0.1,
                   q_yaw_model_a_y=1e-4, q_yaw_model_bias=1e-4)
    options.update(changes)
    return ObserverSettings.from_values(**options)


def covariance(state: YawFilterState) -> np.ndarray:
    """The whole 7 x 7 P from its packed upper triangle."""
    return np.array([[state.P[packed_index(STATE_COUNT, i, j)] for j in range(STATE_COUNT)]
                     for i in range(STATE_COUNT)])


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


def run(state, settings, t, r, delta, a_y, speed):
    """The samples through `yaw_filter_step` from `state`: the last state and the estimates of dr/dt."""
    out, previous = [], t[0]
    for tk, rk, dk, ak in zip(t, r, delta, a_y):
        state, estimate = yaw_filter_step(state, tk - previous, rk, dk, ak, speed, VEHICLE, settings.yaw, settings.kalman)
        out.append(estimate)
        previous = tk
    return state, np.array(out)


def test_without_the_model_it_is_the_constant_jerk_differentiator():
    """yaw_model off: the first three states are section 4.5's filter (same arithmetic up to round-off)."""
    t, r, delta, a_y, _ = single_track_truck(duration=5.0)
    reference, expected = KalmanDifferentiatorState(), []
    for h, z in zip(np.diff(t, prepend=t[0]), r):
        reference, estimate = kalman_differentiator_step(reference, h, z, 3.0, NOISE, 0.1)
        expected.append(estimate)
    _, estimate = run(YawFilterState(), settings(model=False), t, r, delta, a_y, 15.0)
    np.testing.assert_allclose(estimate, expected, rtol=0, atol=1e-12)


def test_the_model_learns_its_weights_and_cuts_the_error():
    """On a truck that obeys the relation, the weights converge and dr/dt is several times better
    than the differentiator's alone."""
    weights = (0.5, 12.0, 0.02)
    t, r, delta, a_y, truth = single_track_truck(weights)
    with_model, estimate = run(YawFilterState(), settings(), t, r, delta, a_y, 15.0)
    _, alone = run(YawFilterState(), settings(model=False), t, r, delta, a_y, 15.0)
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
    with_model, estimate = run(YawFilterState(), settings(), t, r, delta + bias, a_y, 15.0)
    _, unbiased = run(YawFilterState(), settings(), t, r, delta, a_y, 15.0)
    late = t > 10.0
    error_biased = np.sqrt(np.mean((estimate[late] - truth[late]) ** 2))
    error_unbiased = np.sqrt(np.mean((unbiased[late] - truth[late]) ** 2))
    assert error_biased < 1.5 * error_unbiased, (error_biased, error_unbiased)
    assert with_model.x[6] == pytest.approx(-sum(weights[:2]) * bias, rel=0.15)  # dr/dt = w . regressors + b


def test_below_the_minimum_speed_the_model_is_not_used():
    t, r, delta, a_y, _ = single_track_truck(duration=5.0)
    slow = 0.99 * YAW_MODEL_MIN_SPEED
    np.testing.assert_array_equal(run(YawFilterState(), settings(), t, r, delta, a_y, slow)[1],
                                  run(YawFilterState(), settings(model=False), t, r, delta, a_y, slow)[1])


def test_a_held_frame_is_predicted_over_model_and_all():
    """A repeated yaw rate within hold_max is no measurement: the filter predicts, whatever delta does."""
    s = settings()
    t, r, delta, a_y, _ = single_track_truck(duration=2.0)
    state, _ = run(YawFilterState(), s, t, r, delta, a_y, 15.0)
    held_state, held = yaw_filter_step(state, STEP, state.last_measurement, 0.3, 2.0, 15.0, VEHICLE, s.yaw, s.kalman)
    x1, x2 = state.x[1], state.x[2]
    assert held == pytest.approx(x1 + STEP * x2, rel=0, abs=1e-15)
    assert held_state.x[3:] == state.x[3:]  # weights and offset untouched


def test_state_round_trip_continues_identically():
    """The state is all there is: saved as its flat vector of floats (what the FMUs serialise) and
    restored into a fresh state, it continues exactly as the filter it was taken from."""
    t, r, delta, a_y, _ = single_track_truck(duration=3.0)
    s = settings()
    state, _ = run(YawFilterState(), s, t[:150], r[:150], delta[:150], a_y[:150], 15.0)
    saved = flatten(state)
    last, first = run(state, s, t[149:], r[149:], delta[149:], a_y[149:], 15.0)
    restored = unflatten(YawFilterState(), saved)
    assert restored == state
    again, continued = run(restored, s, t[149:], r[149:], delta[149:], a_y[149:], 15.0)
    np.testing.assert_array_equal(continued, first)
    assert again == last


def test_covariance_stays_symmetric_and_positive():
    """P is kept as its upper triangle (`kalman.packed_index`), so the whole matrix is symmetric by
    construction; it stays positive definite."""
    t, r, delta, a_y, _ = single_track_truck(duration=10.0)
    state, _ = run(YawFilterState(), settings(), t, r, delta, a_y, 15.0)
    assert len(state.P) == STATE_COUNT * (STATE_COUNT + 1) // 2  # no lower triangle to drift from the upper one
    P = covariance(state)
    assert np.array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0.0


def test_settings_must_be_positive():
    """The settings' range check refuses a model error of 0: each setting of the filter must be > 0."""
    with pytest.raises(ParameterError, match="parameter 'noise_yaw_model' = 0 rad/s2 is out of range.*>= 1e-06"):
        settings(noise_yaw_model=0.0)
