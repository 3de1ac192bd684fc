"""The lateral force filter (docs/method.md section 5.8) on closed-form cases.

The filter is `lateral_filter.lateral_filter_step` (and `lateral_filter_predict`) on a `LateralFilterState`;
the estimator keeps one per axle in its state's `lateral`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from truck_contact_forces import ContactForceEstimator
from truck_contact_forces.lateral_filter import LateralFilterState, lateral_filter_predict, lateral_filter_step
from truck_contact_forces.reconstruction import lateral_forces_lateral_mode
from truck_contact_forces.settings import ObserverSettings
from truck_contact_forces.tuning import START_RATE_DEVIATION
from truck_contract.signals import FORCE_NAMES, INPUT_NAMES
from truck_contract.vehicle_model import twin_scrub_moment

H = 0.01        # s, the communication step
LOAD = 41.0e3   # N, the empty road truck's rear axle
RATIO = 0.05    # -, F_y / F_z
NOISE = 200.0   # N, 1 sigma: 0.02 m/s2 on 10 t
Q = ObserverSettings().lateral.q_lateral_filter  # 1/s3


def transition() -> tuple[np.ndarray, np.ndarray]:
    """F and Q of the constant-rate model over H (section 5.8)."""
    F = np.array([[1.0, H], [0.0, 1.0]])
    Qd = Q * np.array([[H ** 3 / 3.0, H ** 2 / 2.0], [H ** 2 / 2.0, H]])
    return F, Qd


def covariance(k: LateralFilterState) -> np.ndarray:
    p00, p01, p11 = k.P
    return np.array([[p00, p01], [p01, p11]])


def test_prediction_is_the_constant_rate_model():
    k, _ = lateral_filter_step(LateralFilterState(), 0.0, RATIO * LOAD, LOAD, NOISE, Q)
    k = k._replace(ratio=0.1, rate=0.5, P=(1e-4, 2e-5, 0.3))
    before = covariance(k)
    k = lateral_filter_predict(k, H, Q)
    F, Qd = transition()
    assert k.ratio == pytest.approx(0.1 + H * 0.5, rel=1e-15)
    np.testing.assert_allclose(covariance(k), F @ before @ F.T + Qd, rtol=1e-12)


def test_first_sample_passes_through_with_the_start_variances():
    k, out = lateral_filter_step(LateralFilterState(), 0.0, 1234.0, LOAD, NOISE, Q)
    assert out == 1234.0
    assert k.ratio == 1234.0 / LOAD and k.rate == 0.0
    assert k.P == pytest.approx(((NOISE / LOAD) ** 2, 0.0, START_RATE_DEVIATION ** 2))
    k = lateral_filter_predict(k, 0.0, Q)  # no time, no change
    assert k.P == pytest.approx(((NOISE / LOAD) ** 2, 0.0, START_RATE_DEVIATION ** 2))


def test_steady_state_covariance_is_the_riccati_equations():
    """At a constant load the filter's covariance converges to the discrete algebraic Riccati equation's
    solution for z = W mu + noise (the prior), and its update (the posterior)."""
    k = LateralFilterState()
    rng = np.random.default_rng(1)
    for i in range(5000):
        k, _ = lateral_filter_step(k, H, RATIO * LOAD + NOISE * rng.standard_normal(), LOAD, NOISE, Q)
    F, Qd = transition()
    Hm = np.array([[LOAD, 0.0]])
    prior = solve_discrete_are(F.T, Hm.T, Qd, np.array([[NOISE ** 2]]))
    gain = prior @ Hm.T / (Hm @ prior @ Hm.T + NOISE ** 2)
    posterior = prior - gain @ Hm @ prior
    np.testing.assert_allclose(covariance(k), posterior, rtol=1e-6)


def test_a_ramp_of_the_ratio_is_followed_without_lag():
    """The constant-rate model follows mu = mu0 + c t with no error in the steady state."""
    k, out = LateralFilterState(), []
    rate = 0.2  # 1/s
    for i in range(3000):
        k, force = lateral_filter_step(k, H if i else 0.0, (RATIO + rate * i * H) * LOAD, LOAD, NOISE, Q)
        out.append(force)
    truth = (RATIO + rate * np.arange(3000) * H) * LOAD
    assert abs(out[-1] - truth[-1]) < 1e-6 * truth[-1]
    assert k.rate == pytest.approx(rate, rel=1e-6)


def run_swing(filter_load: bool, seed: int) -> tuple[float, float, float, float]:
    """A constant ratio on a load swinging by 30 % at the wheel hop's 10 Hz, the balance's force with white
    noise; returns the RMS error of the output [N], the RMS error the filter's covariance predicts (W sqrt(P00))
    [N], that of the raw force [N] and the swing's RMS [N], after the first 10 s."""
    rng = np.random.default_rng(seed)
    t = np.arange(4000) * H
    load = LOAD * (1.0 + 0.3 * np.sin(2.0 * math.pi * 10.0 * t))
    truth = RATIO * load
    raw = truth + NOISE * rng.standard_normal(t.size)
    k = LateralFilterState()
    out, predicted = np.empty(t.size), np.empty(t.size)
    for i in range(t.size):
        k, out[i] = lateral_filter_step(k, H if i else 0.0, raw[i], load[i] if filter_load else LOAD, NOISE, Q)
        predicted[i] = load[i] * math.sqrt(k.P[0])
    rms = lambda x: float(np.sqrt(np.mean(x[1000:] ** 2)))
    return rms(out - truth), rms(predicted), rms(raw - truth), float(np.std(truth[1000:]))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_output_keeps_the_loads_swing_and_drops_the_noise(seed):
    error, predicted, raw, swing = run_swing(True, seed)
    # the filter is consistent: its error is what its covariance says, and well below the raw force's
    assert 0.85 * predicted < error < 1.15 * predicted
    assert error < 0.7 * raw
    # a filter of the force itself (the load taken constant, about 6 Hz wide here) loses most of the 10 Hz swing
    constant_error, _, _, _ = run_swing(False, seed)
    assert constant_error > 0.6 * swing and constant_error > 2.5 * error


def run_noisier(actual: float, told: float, checked: bool) -> tuple[float, float]:
    """A ratio swinging by 20 % at 0.5 Hz (a lane change) on a load swinging by 30 % at 10 Hz, the balance's
    force with `actual` [N] of white noise, the filter told `told` [N]; `checked` False holds the balance fit
    at 1. Returns the output's RMS error [N] and the mean balance fit, after the first 10 s."""
    rng = np.random.default_rng(4)
    t = np.arange(4000) * H
    load = LOAD * (1.0 + 0.3 * np.sin(2.0 * math.pi * 10.0 * t))
    truth = RATIO * (1.0 + 0.2 * np.sin(2.0 * math.pi * 0.5 * t)) * load
    raw = truth + actual * rng.standard_normal(t.size)
    k = LateralFilterState()
    out, fit = np.empty(t.size), np.empty(t.size)
    for i in range(t.size):
        k, out[i] = lateral_filter_step(k, H if i else 0.0, raw[i], load[i], told, Q)
        if not checked:
            k = k._replace(balance_fit=1.0)
        fit[i] = k.balance_fit
    return float(np.sqrt(np.mean((out - truth)[1000:] ** 2))), float(np.mean(fit[1000:]))


def test_the_filter_weighs_a_balance_noisier_than_told_less():
    """Section 5.8: the balance's normalised innovation squared, averaged over BALANCE_FIT_WINDOW, stays below 1
    at the noise the filter was told (the output within 1 % of the unchecked filter's), and shows a balance five
    times noisier (measured 8.1): the filter then takes its noise as that much larger, and its error falls most
    of the way from the unchecked filter's to that of a filter told the true noise (measured 568, 462, 413 N)."""
    error, fit = run_noisier(NOISE, NOISE, True)
    assert fit < 1.0
    assert error == pytest.approx(run_noisier(NOISE, NOISE, False)[0], rel=0.01)
    error, fit = run_noisier(5.0 * NOISE, NOISE, True)
    unchecked, told = run_noisier(5.0 * NOISE, NOISE, False)[0], run_noisier(5.0 * NOISE, 5.0 * NOISE, False)[0]
    assert fit > 4.0
    assert error < 0.85 * unchecked
    assert error < 1.2 * told


def test_the_estimator_filters_only_in_the_lateral_mode_and_when_asked(road_truck):
    """With the filter off, the estimator's lateral forces are the balance's (section 5.2); with it on they differ
    by less than the balance's noise on a smooth input, and the paper mode is unchanged by the setting."""
    n = 300
    times = np.arange(n) * H
    inputs = np.zeros((n, len(INPUT_NAMES)))
    idx = {name: i for i, name in enumerate(INPUT_NAMES)}
    inputs[:, idx["omega_f"]] = 20.0 / road_truck.r_w_f
    inputs[:, idx["omega_r"]] = 20.0 / road_truck.r_w_r
    inputs[:, idx["delta"]] = 0.02 * np.sin(2.0 * math.pi * 0.5 * times)
    a_y_noise = 0.02 * np.random.default_rng(4).standard_normal(n)  # m/s2
    inputs[:, idx["a_y"]] = 2.0 * np.sin(2.0 * math.pi * 0.5 * times - 0.3) + a_y_noise
    inputs[:, idx["yaw_rate"]] = 0.1 * np.sin(2.0 * math.pi * 0.5 * times - 0.2)
    weight = road_truck.m * 9.81
    front = weight * road_truck.front_axle_share
    inputs[:, [idx["F_s_fl"], idx["F_s_fr"]]] = (front - road_truck.m_a_f * 9.81) / 2.0
    inputs[:, [idx["F_s_rl"], idx["F_s_rr"]]] = (weight - front - road_truck.m_a_r * 9.81) / 2.0
    lateral = [FORCE_NAMES.index("F_y_f"), FORCE_NAMES.index("F_y_r")]

    def forces(**settings):
        est = ContactForceEstimator(road_truck, ObserverSettings.from_values(**settings))
        return np.array([est.update(t, u) for t, u in zip(times, inputs)])[:, lateral]

    off, on = forces(lateral_filter=False), forces()
    # the filter off: each sample's balance (no roll acceleration on flat springs, F_x_f sin(delta) small)
    est = ContactForceEstimator(road_truck, ObserverSettings.from_values(lateral_filter=False))
    est.update(times[0], inputs[0])
    yaw_acc = est.derivatives[0]
    F_x_f = est.forces[0]
    # and the rear twins' scrub moment at the rear axle's load, the yaw rate and the wheels' 20 m/s
    twins = twin_scrub_moment(road_truck.tyre_slip_stiffness_r, weight - front, road_truck.twin_spacing_r,
                              inputs[0, idx["yaw_rate"]], 20.0)
    np.testing.assert_allclose(off[0], lateral_forces_lateral_mode(road_truck, inputs[0, idx["delta"]], F_x_f,
                                                                   inputs[0, idx["a_y"]], yaw_acc, 0.0, (0.0, 0.0),
                                                                   twins), rtol=1e-12)
    noise = road_truck.m * 0.02  # N
    difference = np.abs(on - off)[50:]
    assert 0.0 < difference.mean() < 2.0 * noise
    paper = dict(lateral_mode=1)
    np.testing.assert_array_equal(forces(**paper), forces(**paper, lateral_filter=False))


def test_the_state_round_trip_includes_the_filters(road_truck):
    est = ContactForceEstimator(road_truck)
    u = np.zeros(len(INPUT_NAMES))
    u[INPUT_NAMES.index("omega_f")] = u[INPUT_NAMES.index("omega_r")] = 30.0
    u[INPUT_NAMES.index("a_y")] = 1.0
    for i in range(20):
        est.update(i * H, u)
    state = est.get_state()
    ratios = est.state.lateral  # the two LateralFilterStates
    assert all(isinstance(f, LateralFilterState) and f.initialised == 1.0 for f in ratios)
    est.update(20 * H, u * 1.5)  # a different sample moves the filters
    assert est.state.lateral != ratios
    est.set_state(state)
    assert est.state.lateral == ratios
