"""Closed-form checks of the differentiators (docs/method.md section 4) on known smooth signals."""

from __future__ import annotations

import numpy as np
import pytest

from truck_contact_forces.observers import FirstOrderSlidingModeObserver, SuperTwistingDifferentiator
from truck_contact_forces.settings import levant_bound

OMEGA = 2.0  # rad/s; x = 1 + sin(OMEGA t): |x''| <= OMEGA^2 = 4, |x'''| <= OMEGA^3 = 8


def differentiate(observer, h, duration=3.0, known=None):
    t = np.arange(0.0, duration, h)
    x = 1.0 + np.sin(OMEGA * t)
    estimate = np.array([observer.step(h, [xi], None if known is None else [known(ti)])[0]
                         for xi, ti in zip(x, t)])
    return t, estimate - OMEGA * np.cos(OMEGA * t)


@pytest.mark.parametrize("h", [1e-3, 5e-3, 1e-2])
def test_implicit_super_twisting_error_is_that_of_the_mean_slope(h):
    # On the sliding surface the implicit estimate is the mean slope over the step:
    # error <= (h/2) max|x''|, reached within 0.05 s from z = 0 (alpha = 600 > 2/0.05).
    observer = SuperTwistingDifferentiator([600.0], [40.0], lead_compensation=False)
    t, error = differentiate(observer, h)
    assert np.max(np.abs(error[t >= 0.05])) <= 0.5 * h * OMEGA ** 2 * (1 + 1e-6)
    assert all(observer.sliding)


@pytest.mark.parametrize("h", [1e-3, 5e-3, 1e-2])
def test_lead_compensation_makes_the_error_second_order(h):
    # Linear extrapolation of the mean slope by h/2: error <= (h^2/3) max|x'''| (BDF2 remainder).
    observer = SuperTwistingDifferentiator([600.0], [40.0], lead_compensation=True)
    t, error = differentiate(observer, h)
    assert np.max(np.abs(error[t >= 0.05])) <= h * h / 3.0 * OMEGA ** 3 * 1.01


def test_implicit_step_solves_the_backward_euler_inclusion_off_the_surface():
    # One step from a large error: e + h lambda sqrt|e| sign(e) + h^2 alpha sign(e) = w.
    h, alpha, lam = 0.01, 600.0, 40.0
    observer = SuperTwistingDifferentiator([alpha], [lam], lead_compensation=False)
    observer.step(0.0, [0.0])
    observer.step(h, [1.0])             # w = 1 >> h^2 alpha = 0.06: off the surface
    e = 1.0 - observer.x_hat[0]
    residual = e + h * lam * np.sqrt(abs(e)) * np.sign(e) + h * h * alpha * np.sign(e) - 1.0
    assert not observer.sliding[0]
    assert abs(residual) < 1e-14
    assert observer.z[0] == pytest.approx(h * alpha)


def test_explicit_super_twisting_converges_with_small_steps():
    # Forward Euler at 10 us: Levant's differentiator converges; the accuracy is of order alpha h.
    h = 1e-5
    observer = SuperTwistingDifferentiator([600.0], [40.0], implicit=False)
    t, error = differentiate(observer, h, duration=1.0)
    assert np.max(np.abs(error[t >= 0.05])) <= 2.0 * 600.0 * h


def test_first_order_explicit_raw_estimate_chatters_between_f_plus_and_minus_K():
    observer = FirstOrderSlidingModeObserver([5.0], implicit=False)
    t, error = differentiate(observer, 1e-3)
    estimate = error + OMEGA * np.cos(OMEGA * t)
    assert set(np.round(estimate[t > 0.5], 12)) == {-5.0, 5.0}


def test_first_order_implicit_picks_the_equivalent_injection():
    observer = FirstOrderSlidingModeObserver([5.0], lead_compensation=False)
    t, error = differentiate(observer, 1e-3)
    assert np.max(np.abs(error[t >= 0.05])) <= 0.5 * 1e-3 * OMEGA ** 2 * (1 + 1e-6)


def test_known_input_variant_estimates_only_the_unknown_part():
    # x' = f_known + u with f_known = 3 cos(t) known: z tracks u = x' - f_known (its step mean),
    # and the derivative estimate is f_known + u with the half-step lead.
    observer = SuperTwistingDifferentiator([600.0], [40.0], use_known_input=True)
    h = 1e-3
    t = np.arange(0.0, 2.0, h)
    u = OMEGA * np.cos(OMEGA * t)
    x = 1.0 + np.sin(OMEGA * t) + 3.0 * np.sin(t)
    errors = []
    for xi, ti, ui in zip(x, t, u):
        derivative = observer.step(h, [xi], [3.0 * np.cos(ti)])
        errors.append(derivative[0] - 3.0 * np.cos(ti) - ui)
    errors = np.abs(np.array(errors))[t >= 0.05]
    assert errors.max() <= h * h / 3.0 * (OMEGA ** 3 + 3.0) * 1.01
    # z = mean of u over the last step, up to the trapezoid error of the known input's mean,
    # h^2/12 max|f''| with f = 3 cos(t)
    u_mean_last_step = (np.sin(OMEGA * t[-1]) - np.sin(OMEGA * t[-2])) / h
    assert observer.z[0] == pytest.approx(u_mean_last_step, abs=h * h / 12.0 * 3.0 * 1.01)


def test_first_order_gain_below_the_unknown_bound_loses_sliding():
    # Paper (14): K must exceed |unknown part| (here up to 2 rad/s2). With K = 1 the observer
    # leaves the sliding surface whenever |x'| > 1; with K = 3 it never does after start-up.
    h = 1e-3
    t = np.arange(0.0, 3.0, h)
    x = 1.0 + np.sin(OMEGA * t)
    for K, expect_always_sliding in ((1.0, False), (3.0, True)):
        observer = FirstOrderSlidingModeObserver([K])
        sliding = np.array([(observer.step(h, [xi]), observer.sliding[0])[1] for xi in x])
        assert sliding[t >= 0.05].all() == expect_always_sliding


def test_state_snapshot_restores_exactly():
    observer = SuperTwistingDifferentiator([600.0, 50.0], [40.0, 10.0])
    for k in range(20):
        observer.step(0.01, [np.sin(0.1 * k), np.cos(0.1 * k)])
    state = observer.get_state()
    first = observer.step(0.01, [0.3, 0.4])
    observer.step(0.01, [5.0, -5.0])
    observer.set_state(state)
    np.testing.assert_array_equal(observer.step(0.01, [0.3, 0.4]), first)


def test_gains_must_be_positive():
    with pytest.raises(ValueError, match="alpha = \\[0.0\\] must be finite and > 0"):
        SuperTwistingDifferentiator([0.0], [40.0])
    with pytest.raises(ValueError, match="K = \\[-1.0\\] must be finite and > 0"):
        FirstOrderSlidingModeObserver([-1.0])


def test_levant_bound_of_the_paper_gains():
    # alpha = 600, lambda = 40: 4 L^2 + 4000 L - 960000 <= 0, i.e. L <= 200 rad/s3;
    # the paper's sigma = 10 is well inside, and L = 10 needs only lambda >= 6.4.
    assert levant_bound(600.0, 40.0) == pytest.approx(200.0)
    assert levant_bound(600.0, 6.44) >= 10.0 > levant_bound(600.0, 6.3)
