"""The reconstruction (docs/method.md sections 5, 3.2) inverts the forward model (section 3) exactly."""

from __future__ import annotations

import numpy as np
import pytest

from truck_contact_forces.reconstruction import (axle_roll_lateral_force, axle_vertical_forces, lateral_forces_lateral_mode,
                                                 lateral_forces_paper_mode, longitudinal_forces)
from truck_contract.constants import GRAVITY
from truck_contract.vehicle_model import (axle_accelerations, body_accelerations, front_axle_lateral_force,
                                          twin_scrub_moment, wheel_accelerations, wheel_difference_moment)

RNG = np.random.default_rng(2009)
N = 2000


@pytest.fixture(params=["road_truck", "mining_truck"])
def vehicle(request):
    return request.getfixturevalue(request.param)


def random_forces(scale=3e4):
    delta = RNG.uniform(-0.7, 0.7, N)
    delta[:10] = 0.0  # the lateral mode is regular at delta = 0
    return delta, *(RNG.uniform(-scale, scale, N) for _ in range(4))


def test_longitudinal_forces_invert_the_wheel_equations(vehicle):
    _, F_x_f, F_x_r, _, _ = random_forces()
    T_f, T_r = RNG.uniform(-2e4, 2e4, N), RNG.uniform(-2e4, 2e4, N)
    F_z_f, F_z_r = RNG.uniform(5e4, 4e5, N), RNG.uniform(5e4, 4e5, N)  # with rolling resistance if f_rr > 0
    omega_f_dot, omega_r_dot = wheel_accelerations(vehicle, T_f, T_r, F_x_f, F_x_r, F_z_f, F_z_r)
    got_f, got_r = longitudinal_forces(vehicle, T_f, T_r, omega_f_dot, omega_r_dot, F_z_f, F_z_r)
    np.testing.assert_allclose(got_f, F_x_f, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got_r, F_x_r, rtol=0, atol=1e-9)


def test_lateral_mode_inverts_the_lateral_and_yaw_equations(vehicle):
    delta, F_x_f, F_x_r, F_y_f, F_y_r = random_forces()
    _, a_y, yaw_acc = body_accelerations(vehicle, delta, F_x_f, F_x_r, F_y_f, F_y_r)
    got_f, got_r = lateral_forces_lateral_mode(vehicle, delta, F_x_f, a_y, yaw_acc)
    np.testing.assert_allclose(got_f, F_y_f, rtol=0, atol=1e-8)
    np.testing.assert_allclose(got_r, F_y_r, rtol=0, atol=1e-8)


def test_paper_mode_inverts_the_longitudinal_and_yaw_equations(vehicle):
    delta, F_x_f, F_x_r, F_y_f, F_y_r = random_forces()
    steered = np.abs(delta) > 0.05  # singular at delta = 0 (section 5)
    a_x, _, yaw_acc = body_accelerations(vehicle, delta, F_x_f, F_x_r, F_y_f, F_y_r)
    got_f, got_r = lateral_forces_paper_mode(vehicle, delta[steered], F_x_f[steered], F_x_r[steered],
                                             a_x[steered], yaw_acc[steered])
    np.testing.assert_allclose(got_f, F_y_f[steered], rtol=0, atol=1e-6)
    np.testing.assert_allclose(got_r, F_y_r[steered], rtol=0, atol=1e-6)


def test_axle_model_inverts_the_forward_axle_equations(vehicle):
    F_s_l, F_s_r = RNG.uniform(3e4, 2e5, N), RNG.uniform(3e4, 2e5, N)
    F_z_l, F_z_r = F_s_l + RNG.uniform(0, 2e4, N), F_s_r + RNG.uniform(0, 2e4, N)
    F_y, a_y = RNG.uniform(-5e4, 5e4, N), RNG.uniform(-4, 4, N)
    p = vehicle
    for h_rc, ratio in ((p.h_a_r, 0.0), (0.0, 0.0), (p.h_rc_r, 4.7)):
        a_z, a_phi = axle_accelerations(p.m_a_r, p.I_a_r, p.l_t_r, p.l_s_r, h_rc, p.h_a_r, F_z_l, F_z_r, F_s_l, F_s_r,
                                        F_y, a_y, ratio)
        got_l, got_r = axle_vertical_forces(p.m_a_r, p.I_a_r, p.l_t_r, p.l_s_r, h_rc, F_s_l, F_s_r, a_z, a_phi, F_y,
                                            ratio, a_y, p.h_a_r)
        np.testing.assert_allclose(got_l, F_z_l, rtol=0, atol=1e-8)
        np.testing.assert_allclose(got_r, F_z_r, rtol=0, atol=1e-8)


def test_anti_roll_bar_moment_is_read_from_the_spring_force_difference(road_truck):
    # Body rolled by dphi relative to the axle, springs k_s at +-l_s and a bar of q times their
    # roll stiffness: the axle carries l_s (F_s_l - F_s_r) + k_arb dphi = -(1 + q) 2 k_s l_s^2 dphi.
    p, k_s, dphi, q = road_truck, 2.5e5, 0.03, 4.7
    F_s_l, F_s_r = 4.5e4 - k_s * p.l_s_r * dphi, 4.5e4 + k_s * p.l_s_r * dphi
    k_arb = q * 2.0 * k_s * p.l_s_r ** 2
    F_z_l, F_z_r = axle_vertical_forces(p.m_a_r, p.I_a_r, p.l_t_r, p.l_s_r, 0.0, F_s_l, F_s_r, 0.0, 0.0, 0.0, q)
    springs_moment = p.l_s_r * (F_s_l - F_s_r)
    assert p.l_t_r * (F_z_l - F_z_r) == pytest.approx(springs_moment - k_arb * dphi, rel=1e-12)


def test_the_dampers_moment_is_their_force_difference_times_the_spring_track(road_truck):
    # Body rolling at dphi/dt relative to the axle, dampers c at +-l_s: F_d_l - F_d_r =
    # -2 c l_s dphi/dt, which the axle takes as the springs' force, without the bar's factor 1 + q.
    p, c, roll_rate, q = road_truck, 1.6e4, 0.2, 4.7
    F_d = -2.0 * c * p.l_s_r * roll_rate
    args = (p.m_a_r, p.I_a_r, p.l_t_r, p.l_s_r, 0.0, 4.4e4, 4.6e4, 0.0, 0.0, 0.0, q)
    with_dampers, without = axle_vertical_forces(*args, damper_difference=F_d), axle_vertical_forces(*args)
    moment = p.l_t_r * ((with_dampers[0] - with_dampers[1]) - (without[0] - without[1]))
    assert moment == pytest.approx(p.l_s_r * F_d, rel=1e-12)
    assert sum(with_dampers) == pytest.approx(sum(without), rel=1e-15)  # a roll moment only

    # their heave force adds to the axle load and splits equally: no roll moment
    heave = axle_vertical_forces(*args, damper_sum=900.0)
    assert (heave[0] - without[0], heave[1] - without[1]) == pytest.approx((450.0, 450.0), rel=1e-12)


def test_the_axles_share_of_the_bodys_roll_acceleration_adds_to_the_lateral_balance(vehicle):
    # the accelerometer on the rolling body reads a_p - h_s d2phi/dt2, the axles move with a_p: the lateral
    # forces carry m a_y + m_u h_s d2phi/dt2 (roll_force), and the yaw balance is unchanged
    delta, F_x_f, F_x_r, F_y_f, F_y_r = random_forces()
    _, a_y, yaw_acc = body_accelerations(vehicle, delta, F_x_f, F_x_r, F_y_f, F_y_r)
    roll_force = 2500.0  # N
    got_f, got_r = lateral_forces_lateral_mode(vehicle, delta, F_x_f, a_y - roll_force / vehicle.m, yaw_acc,
                                               roll_force)
    np.testing.assert_allclose(got_f, F_y_f, rtol=0, atol=1e-8)
    np.testing.assert_allclose(got_r, F_y_r, rtol=0, atol=1e-8)


def test_each_axles_roll_about_its_roll_centre_adds_its_own_lateral_inertia(road_truck):
    # an axle rolling at a_phi about its joint d = h_rc - h_a above its CG moves its CG sideways at d a_phi: the
    # tyres' forces carry m a_y + e_f + e_r, and the yaw balance l_f e_f - l_r e_r more (e = m_a d a_phi)
    p = road_truck
    delta, F_x_f, F_x_r, F_y_f, F_y_r = random_forces()
    _, a_y, yaw_acc = body_accelerations(p, delta, F_x_f, F_x_r, F_y_f, F_y_r)
    a_phi_f, a_phi_r = 12.0, -7.0  # rad/s2
    e_f = axle_roll_lateral_force(p.m_a_f, p.h_rc_f, p.h_a_f, a_phi_f)
    e_r = axle_roll_lateral_force(p.m_a_r, p.h_rc_r, p.h_a_r, a_phi_r)
    assert e_f == pytest.approx(p.m_a_f * (p.h_rc_f - p.h_a_f) * a_phi_f, rel=1e-15) and e_r < 0.0
    got_f, got_r = lateral_forces_lateral_mode(p, delta, F_x_f, a_y - (e_f + e_r) / p.m,
                                               yaw_acc - (p.l_f * e_f - p.l_r * e_r) / p.I_z, 0.0, (e_f, e_r))
    np.testing.assert_allclose(got_f, F_y_f, rtol=0, atol=1e-7)
    np.testing.assert_allclose(got_r, F_y_r, rtol=0, atol=1e-7)
    assert axle_roll_lateral_force(p.m_a_r, p.h_a_r, p.h_a_r, a_phi_r) == 0.0  # roll centre at the CG: none


def test_the_twin_tyres_scrub_moment_leaves_the_yaw_balance_in_both_modes(vehicle):
    # a yaw moment besides the axles' lateral forces' (the rear twins' scrub): the forward model's yaw
    # acceleration carries it, and both modes take it off before splitting the lateral forces
    delta, F_x_f, F_x_r, F_y_f, F_y_r = random_forces()
    yaw_rate, speed = RNG.uniform(-0.5, 0.5, F_y_f.size), RNG.uniform(3.0, 30.0, F_y_f.size)
    twins = twin_scrub_moment(19.0, 2.0e5, 0.7, yaw_rate, speed)
    assert np.all(twins * yaw_rate <= 0.0)  # against the yaw rate
    assert twin_scrub_moment(19.0, 2.0e5, 0.7, 0.2, 10.0) == pytest.approx(-19.0 * 2.0e5 * 0.49 * 0.2 / 40.0)
    a_x, a_y, yaw_acc = body_accelerations(vehicle, delta, F_x_f, F_x_r, F_y_f, F_y_r, twins)
    steered = delta != 0.0  # the paper mode divides by sin(delta)
    with np.errstate(divide="ignore", invalid="ignore"):
        paper = lateral_forces_paper_mode(vehicle, delta, F_x_f, F_x_r, a_x, yaw_acc, twins)
    for got, rows in ((lateral_forces_lateral_mode(vehicle, delta, F_x_f, a_y, yaw_acc, 0.0, (0.0, 0.0), twins),
                       slice(None)), (paper, steered)):
        np.testing.assert_allclose(got[0][rows], F_y_f[rows], rtol=0, atol=1e-5)
        np.testing.assert_allclose(got[1][rows], F_y_r[rows], rtol=0, atol=1e-5)


def test_the_wheels_unequal_forces_are_the_yaw_moment_of_each_wheels_force_at_its_place(vehicle):
    # section 5.2: each axle's torque shared evenly between its wheels, each wheel's rolling resistance f_rr F_z
    # its own, the front wheels' lateral forces shared in proportion to their loads and turned by delta: the yaw
    # moment of the eight wheel forces at their contact points, less that of the axles' forces on the centre line
    v = vehicle
    delta, F_x_f, F_x_r, F_y_f, F_y_r = random_forces()
    loads = [RNG.uniform(0.0, 1e5, N) for _ in range(4)]  # N: fl, fr, rl, rr
    loads[0][:5] = loads[1][:5] = 0.0  # a front axle in the air
    f_rr = 0.008
    s, c = np.sin(delta), np.cos(delta)
    moment = np.zeros(N)
    for F_x, F_y, (left, right), x, l_t, steer in ((F_x_f, F_y_f, loads[:2], v.l_f, v.l_t_f, delta),
                                                    (F_x_r, F_y_r, loads[2:], -v.l_r, v.l_t_r, 0.0 * delta)):
        axle_load = left + right
        with np.errstate(divide="ignore", invalid="ignore"):
            shares = [np.where(axle_load > 0.0, load / axle_load, 0.5) for load in (left, right)]
        for load, share, y in ((left, shares[0], l_t), (right, shares[1], -l_t)):
            F_x_wheel = F_x / 2.0 - f_rr * (load - axle_load / 2.0)  # N, the wheel frame's
            F_y_wheel = F_y * share if x > 0.0 else F_y / 2.0  # the rear's split sets no moment
            sw, cw = np.sin(steer), np.cos(steer)
            body_x, body_y = F_x_wheel * cw - F_y_wheel * sw, F_x_wheel * sw + F_y_wheel * cw
            moment += x * body_y - y * body_x
    centre_line = v.l_f * (F_x_f * s + F_y_f * c) - v.l_r * F_y_r
    np.testing.assert_allclose(wheel_difference_moment(f_rr, v.l_t_f, v.l_t_r, delta, F_y_f, *loads),
                               moment - centre_line, rtol=1e-9, atol=1e-6)
    # against the turn: in a left turn (F_y > 0) the right wheels carry more
    assert wheel_difference_moment(f_rr, v.l_t_f, v.l_t_r, 0.1, 2e4, 3e4, 5e4, 4e4, 7e4) < 0.0


def test_axle_model_balances_a_static_load_to_round_off(road_truck):
    p = road_truck
    F_s = 0.5 * (p.m * GRAVITY * p.l_r / p.wheelbase - p.m_a_f * GRAVITY)  # sprung load per side [N]
    F_z_l, F_z_r = axle_vertical_forces(p.m_a_f, p.I_a_f, p.l_t_f, p.l_s_f, p.h_rc_f, F_s, F_s, 0.0, 0.0, 0.0)
    assert F_z_l == F_z_r
    assert F_z_l + F_z_r == pytest.approx(p.m * GRAVITY * p.l_r / p.wheelbase, rel=1e-15)


def test_outer_wheel_is_loaded_in_a_left_turn(road_truck):
    # Section 3.2 sign check: F_y > 0 and more load on the right spring give F_z_r > F_z_l.
    p = road_truck
    F_z_l, F_z_r = axle_vertical_forces(p.m_a_r, p.I_a_r, p.l_t_r, p.l_s_r, p.h_rc_r, 4.0e4, 5.0e4, 0.0, 0.0, 2.0e4)
    assert F_z_r > F_z_l


def test_roll_centre_height_moves_the_split_by_h_fy_over_l_t(road_truck):
    p, F_y = road_truck, 2.0e4
    paper = axle_vertical_forces(p.m_a_r, p.I_a_r, p.l_t_r, p.l_s_r, p.h_a_r, 4.5e4, 4.5e4, 0.0, 0.0, F_y)
    ground = axle_vertical_forces(p.m_a_r, p.I_a_r, p.l_t_r, p.l_s_r, 0.0, 4.5e4, 4.5e4, 0.0, 0.0, F_y)
    assert paper[1] - ground[1] == pytest.approx(p.h_a_r * F_y / p.l_t_r / 2.0, rel=1e-12)


def test_front_axle_lateral_force_is_the_body_y_resultant(road_truck):
    delta, F_x_f, F_y_f = 0.3, 1.0e4, 2.0e4
    _, a_y, _ = body_accelerations(road_truck, delta, F_x_f, 0.0, F_y_f, 0.0)
    assert front_axle_lateral_force(delta, F_x_f, F_y_f) == pytest.approx(road_truck.m * a_y, rel=1e-14)
