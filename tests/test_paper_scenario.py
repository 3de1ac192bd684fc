"""The paper's scenario generator satisfies the forward model (docs/method.md sections 3, 7.1)."""

from __future__ import annotations

import numpy as np
import pytest

from truck_plant.prescribed_forces import Harmonics, PaperScenario, generate
from truck_contract.vehicle_model import axle_accelerations, body_accelerations, twin_scrub_moment, wheel_accelerations


@pytest.fixture(scope="module")
def signals(mining_truck):
    return generate(PaperScenario(), 1e-3, mining_truck)


def test_harmonics_derivative_and_integral_are_consistent():
    h = Harmonics(2.0, ((3.0, 0.7, 0.4), (1.0, 2.0, 1.0)))
    t = np.linspace(0.0, 5.0, 50001)
    np.testing.assert_allclose(np.gradient(h(t), t)[1:-1], h.derivative(t)[1:-1], atol=1e-5)
    trapezoid = np.concatenate([[0.0], np.cumsum(0.5 * (h(t)[1:] + h(t)[:-1]) * np.diff(t))])
    np.testing.assert_allclose(trapezoid, h.integral(t), atol=1e-6)


def test_signals_satisfy_the_model_equations(signals, mining_truck):
    s, p = signals, mining_truck
    # the rear twin tyres' scrub moment (section 3.1) at the rear axle's load, the yaw rate and the speed
    twins = twin_scrub_moment(p.tyre_slip_stiffness_r, s.F_z_rl_true + s.F_z_rr_true, p.twin_spacing_r, s.yaw_rate,
                              s.omega_r * p.r_w_r)
    assert p.twin_spacing_r > 0.0 and np.abs(twins).max() > 100.0  # N.m: the mining truck's twins
    a_x, a_y, yaw_acc = body_accelerations(p, s.delta, s.F_x_f_true, s.F_x_r_true, s.F_y_f_true, s.F_y_r_true,
                                           twins)
    np.testing.assert_allclose(s.a_x, a_x, atol=1e-12)
    np.testing.assert_allclose(s.a_y, a_y, atol=1e-12)
    omega_f_dot, omega_r_dot = wheel_accelerations(p, s.T_f, s.T_r, s.F_x_f_true, s.F_x_r_true,
                                                   s.F_z_fl_true + s.F_z_fr_true, s.F_z_rl_true + s.F_z_rr_true)
    np.testing.assert_allclose(omega_f_dot, s.omega_f_dot_true, atol=1e-12)
    F_y_front = s.F_x_f_true * np.sin(s.delta) + s.F_y_f_true * np.cos(s.delta)
    for axle, F_y in (("f", F_y_front), ("r", s.F_y_r_true)):
        a_z, a_phi = axle_accelerations(*(getattr(p, f"{n}_{axle}") for n in ("m_a", "I_a", "l_t", "l_s", "h_rc", "h_a")),
                                        s[f"F_z_{axle}l_true"], s[f"F_z_{axle}r_true"], s[f"F_s_{axle}l"],
                                        s[f"F_s_{axle}r"], F_y, s.a_y, getattr(p, f"roll_stiffness_ratio_{axle}"))
        np.testing.assert_allclose(s[f"a_z_{axle}"], a_z, atol=1e-12)
        np.testing.assert_allclose(s[f"a_phi_{axle}"], a_phi, atol=1e-12)
    # the measured velocities are the integrals of those derivatives (central differences, O(h^2))
    t = s.time.to_numpy()
    for velocity, derivative in (("yaw_rate", yaw_acc), ("omega_f", omega_f_dot), ("omega_r", omega_r_dot)):
        np.testing.assert_allclose(np.gradient(s[velocity].to_numpy(), t)[1:-1], np.asarray(derivative)[1:-1],
                                   atol=5e-6)


def test_scenario_is_a_steady_curve_with_the_papers_force_levels(signals):
    assert (signals.delta == PaperScenario().delta).all()
    assert signals.yaw_rate.between(0.0, 0.2).all()  # bounded, left turn
    for name in ("F_x_r", "F_y_f", "F_y_r"):
        assert 1e4 <= signals[f"{name}_true"].abs().max() <= 3e4  # paper figure 12
    for name in ("F_z_fl", "F_z_fr", "F_z_rl", "F_z_rr"):
        assert signals[f"{name}_true"].between(1.4e5, 2.5e5).all()  # paper figure 14
    assert (signals.F_z_fr_true > signals.F_z_fl_true).mean() > 0.9  # outer wheel loaded


def test_first_order_gains_of_the_scenario_file_satisfy_condition_14(signals, mining_truck):
    # paper (14): K larger than the bound of the unknown part of each derivative
    from harness.paper_validation import load_configuration
    p = mining_truck
    gains = load_configuration()["observers"]["first_order_raw"]["parameters"]
    assert signals.yaw_acceleration_true.abs().max() < gains["K_r"]
    assert (signals.omega_f_dot_true - signals.T_f / p.I_w_f).abs().max() < gains["K_wf"]
    assert (signals.omega_r_dot_true - signals.T_r / p.I_w_r).abs().max() < gains["K_wr"]
