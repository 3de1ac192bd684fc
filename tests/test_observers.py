"""Closed-form checks of the differentiators (docs/method.md section 4) on known smooth signals.

The sliding-mode observers are `observers.sliding_mode_step` on a `SlidingModeState` of three channels
(yaw_rate, omega_f, omega_r); the observer, its discretisation, lead and gains come from an
`ObserverSettings`. Each test feeds the same signal to all three channels with the same gains, so that
every channel checks the claim.
"""

from __future__ import annotations

import numpy as np
import pytest

from truck_contact_forces.observers import SlidingModeState, sliding_mode_step
from truck_contact_forces.settings import ObserverSettings, levant_bound
from truck_contract.codes import Discretisation, Observer
from truck_contract.parameter_fields import ParameterError
from truck_contract.state_vector import flatten, unflatten

OMEGA = 2.0  # rad/s; x = 1 + sin(OMEGA t): |x''| <= OMEGA^2 = 4, |x'''| <= OMEGA^3 = 8
ZERO = (0.0, 0.0, 0.0)


def super_twisting(alpha=600.0, lam=40.0, known_input=False, **options) -> ObserverSettings:
    """The super-twisting differentiator (or, `known_input`, observer), the same gains on every channel."""
    return ObserverSettings.from_values(observer=Observer.SUPER_TWISTING_KNOWN_INPUT if known_input else Observer.SUPER_TWISTING,
                            alpha_r=alpha, alpha_wf=alpha, alpha_wr=alpha, lambda_r=lam, lambda_wf=lam,
                            lambda_wr=lam, **options)


def first_order(K, **options) -> ObserverSettings:
    """The first-order sliding-mode observer, the same gain on every channel."""
    return ObserverSettings.from_values(observer=Observer.FIRST_ORDER, K_r=K, K_wf=K, K_wr=K, **options)


def differentiate(settings, h, duration=3.0, known=None):
    """Times, the derivative estimate's error on every channel (n, 3), and the last state."""
    t = np.arange(0.0, duration, h)
    x = 1.0 + np.sin(OMEGA * t)
    state, estimate = SlidingModeState(), []
    for xi, ti in zip(x, t):
        state = sliding_mode_step(state, h, (xi,) * 3, ZERO if known is None else (known(ti),) * 3, settings)
        estimate.append(state.derivative)
    return t, np.array(estimate) - OMEGA * np.cos(OMEGA * t)[:, None], state


@pytest.mark.parametrize("h", [1e-3, 5e-3, 1e-2])
def test_implicit_super_twisting_error_is_that_of_the_mean_slope(h):
    # On the sliding surface the implicit estimate is the mean slope over the step:
    # error <= (h/2) max|x''|, reached within 0.05 s from z = 0 (alpha = 600 > 2/0.05).
    t, error, state = differentiate(super_twisting(lead_compensation=False), h)
    assert np.max(np.abs(error[t >= 0.05])) <= 0.5 * h * OMEGA ** 2 * (1 + 1e-6)
    assert state.sliding == (1.0, 1.0, 1.0)


@pytest.mark.parametrize("h", [1e-3, 5e-3, 1e-2])
def test_lead_compensation_makes_the_error_second_order(h):
    # Linear extrapolation of the mean slope by h/2: error <= (h^2/3) max|x'''| (BDF2 remainder).
    t, error, _ = differentiate(super_twisting(lead_compensation=True), h)
    assert np.max(np.abs(error[t >= 0.05])) <= h * h / 3.0 * OMEGA ** 3 * 1.01


def test_implicit_step_solves_the_backward_euler_inclusion_off_the_surface():
    # One step from a large error: e + h lambda sqrt|e| sign(e) + h^2 alpha sign(e) = w.
    h, alpha, lam = 0.01, 600.0, 40.0
    settings = super_twisting(alpha, lam, lead_compensation=False)
    state = sliding_mode_step(SlidingModeState(), 0.0, ZERO, ZERO, settings)
    state = sliding_mode_step(state, h, (1.0,) * 3, ZERO, settings)  # w = 1 >> h^2 alpha = 0.06: off the surface
    for x_hat, sliding, z in zip(state.x_hat, state.sliding, state.z):
        e = 1.0 - x_hat
        residual = e + h * lam * np.sqrt(abs(e)) * np.sign(e) + h * h * alpha * np.sign(e) - 1.0
        assert sliding == 0.0
        assert abs(residual) < 1e-14
        assert z == pytest.approx(h * alpha)


def test_explicit_super_twisting_converges_with_small_steps():
    # Forward Euler at 10 us: Levant's differentiator converges; the accuracy is of order alpha h.
    h = 1e-5
    t, error, _ = differentiate(super_twisting(discretisation=Discretisation.EXPLICIT), h, duration=1.0)
    assert np.max(np.abs(error[t >= 0.05])) <= 2.0 * 600.0 * h


def test_first_order_explicit_raw_estimate_chatters_between_f_plus_and_minus_K():
    t, error, _ = differentiate(first_order(5.0, discretisation=Discretisation.EXPLICIT), 1e-3)
    estimate = error + OMEGA * np.cos(OMEGA * t)[:, None]
    assert set(np.round(estimate[t > 0.5].ravel(), 12)) == {-5.0, 5.0}


def test_first_order_implicit_picks_the_equivalent_injection():
    t, error, _ = differentiate(first_order(5.0, lead_compensation=False), 1e-3)
    assert np.max(np.abs(error[t >= 0.05])) <= 0.5 * 1e-3 * OMEGA ** 2 * (1 + 1e-6)


def test_known_input_variant_estimates_only_the_unknown_part():
    # x' = f_known + u with f_known = 3 cos(t) known: z tracks u = x' - f_known (its step mean),
    # and the derivative estimate is f_known + u with the half-step lead.
    settings = super_twisting(known_input=True)
    h = 1e-3
    t = np.arange(0.0, 2.0, h)
    u = OMEGA * np.cos(OMEGA * t)
    x = 1.0 + np.sin(OMEGA * t) + 3.0 * np.sin(t)
    state, errors = SlidingModeState(), []
    for xi, ti, ui in zip(x, t, u):
        state = sliding_mode_step(state, h, (xi,) * 3, (3.0 * np.cos(ti),) * 3, settings)
        errors.append(np.array(state.derivative) - 3.0 * np.cos(ti) - ui)
    errors = np.abs(np.array(errors))[t >= 0.05]
    assert errors.max() <= h * h / 3.0 * (OMEGA ** 3 + 3.0) * 1.01
    # z = mean of u over the last step, up to the trapezoid error of the known input's mean,
    # h^2/12 max|f''| with f = 3 cos(t)
    u_mean_last_step = (np.sin(OMEGA * t[-1]) - np.sin(OMEGA * t[-2])) / h
    for z in state.z:
        assert z == pytest.approx(u_mean_last_step, abs=h * h / 12.0 * 3.0 * 1.01)


def test_first_order_gain_below_the_unknown_bound_loses_sliding():
    # Paper (14): K must exceed |unknown part| (here up to 2 rad/s2). With K = 1 the observer
    # leaves the sliding surface whenever |x'| > 1; with K = 3 it never does after start-up.
    h = 1e-3
    t = np.arange(0.0, 3.0, h)
    x = 1.0 + np.sin(OMEGA * t)
    for K, expect_always_sliding in ((1.0, False), (3.0, True)):
        settings, state, sliding = first_order(K), SlidingModeState(), []
        for xi in x:
            state = sliding_mode_step(state, h, (xi,) * 3, ZERO, settings)
            sliding.append(state.sliding)
        sliding = np.array(sliding) == 1.0
        assert list(sliding[t >= 0.05].all(axis=0)) == [expect_always_sliding] * 3


def test_state_snapshot_restores_exactly():
    """The state is all there is: saved as its flat vector of floats (what the FMUs serialise) and
    restored after the observer moved on, it continues exactly as the state it was taken from."""
    settings = ObserverSettings.from_values(observer=Observer.SUPER_TWISTING, alpha_r=600.0, alpha_wf=50.0, alpha_wr=200.0,
                                lambda_r=40.0, lambda_wf=10.0, lambda_wr=20.0)
    state = SlidingModeState()
    for k in range(20):
        state = sliding_mode_step(state, 0.01, (np.sin(0.1 * k), np.cos(0.1 * k), np.sin(0.2 * k)), ZERO, settings)
    saved = flatten(state)
    first = sliding_mode_step(state, 0.01, (0.3, 0.4, 0.5), ZERO, settings)
    sliding_mode_step(first, 0.01, (5.0, -5.0, 1.0), ZERO, settings)
    restored = unflatten(SlidingModeState(), saved)
    assert restored == state
    again = sliding_mode_step(restored, 0.01, (0.3, 0.4, 0.5), ZERO, settings)
    np.testing.assert_array_equal(again.derivative, first.derivative)
    assert again == first


def test_gains_must_be_positive():
    """The settings refuse a gain <= 0 (and one below GAIN_K's or GAIN_ALPHA's minimum); an alpha or lambda of 0
    is not a gain of 0 but Levant's rule from the bound L (section 4.4), which gives a positive one."""
    with pytest.raises(ParameterError, match="parameter 'alpha_r' = -600 rad/s3 is out of range"):
        ObserverSettings.from_values(alpha_r=-600.0)
    with pytest.raises(ParameterError, match="parameter 'alpha_wf' = 0.0001 rad/s3 is out of range"):
        ObserverSettings.from_values(alpha_wf=1e-4)
    with pytest.raises(ParameterError, match="parameter 'lambda_wr' = -40 is out of range"):
        ObserverSettings.from_values(lambda_wr=-40.0)
    with pytest.raises(ParameterError, match="parameter 'K_r' = -1 rad/s2 is out of range"):
        ObserverSettings.from_values(K_r=-1.0)
    with pytest.raises(ParameterError, match="parameter 'K_wf' = 0 rad/s2 is out of range"):
        ObserverSettings.from_values(K_wf=0.0)
    derived = ObserverSettings.from_values(alpha_r=0.0, lambda_r=0.0)
    assert derived.gains.alpha[0] > 0.0 and derived.gains.lambda_[0] > 0.0


def test_levant_bound_of_the_paper_gains():
    # alpha = 600, lambda = 40: 4 L^2 + 4000 L - 960000 <= 0, i.e. L <= 200 rad/s3;
    # the paper's sigma = 10 is well inside, and L = 10 needs only lambda >= 6.4.
    assert levant_bound(600.0, 40.0) == pytest.approx(200.0)
    assert levant_bound(600.0, 6.44) >= 10.0 > levant_bound(600.0, 6.3)
