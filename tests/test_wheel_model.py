"""The wheel and tyre filter of observer 4 (docs/method.md section 4.7) on closed-form cases.

The filter is `wheel_model.wheel_filter_step` on a `WheelFilterState` of one axle (here the rear, axle 1);
its settings come from an `ObserverSettings` (the defaults unless a test changes one), the wheel and
tyre from the vehicle.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from truck_contact_forces.kalman import fit_scale, innovation_fit, packed_index
from truck_contact_forces.observers import SlidingModeState, sliding_mode_step
from truck_contact_forces.settings import ObserverSettings
from truck_contact_forces.tuning import MIN_LOAD_SHARE
from truck_contact_forces.tuning import MODEL_FIT_WINDOW
from truck_contact_forces.wheel_model import (STATE_COUNT, WheelFilterState, wheel_axle_constants,
                                              wheel_constants_at_load, wheel_filter_load, wheel_filter_step)
from truck_contract.codes import Observer
from truck_contract.constants import GRAVITY
from truck_contract.parameter_fields import ParameterError
from truck_contract.state_vector import flatten, unflatten

I_W, R_W = 80.0, 0.51               # kg.m2, m: the road truck's rear axle
SLIP_STIFFNESS, SIGMA = 6.0, 0.4    # -, m
LOAD = 1.0e5                        # N
SPEED = 14.0                        # m/s
REAR = 1                            # the axle `wheel_filter_step` takes of VEHICLE
# what the filter reads of a vehicle for the rear axle (`wheel_model.wheel_axle_constants`): its static load is LOAD,
# where SIGMA holds
VEHICLE = SimpleNamespace(I_w_r=I_W, r_w_r=R_W, tyre_slip_stiffness_r=SLIP_STIFFNESS, tyre_relaxation_length_r=SIGMA,
                          m=LOAD / GRAVITY, front_axle_share=0.0)


class Wheel:
    """The tests' handle on one filter: its `WheelFilterState` (`state`) and settings, stepped by
    `wheel_filter_step`."""

    def __init__(self, settings: ObserverSettings, state: WheelFilterState = WheelFilterState(),
                 vehicle=VEHICLE) -> None:
        self.settings, self.state, self.axle = settings, state, wheel_axle_constants(vehicle, REAR)

    def step(self, h, omega, torque, a_x, load, speed) -> float:
        self.state, rate = wheel_filter_step(self.state, h, omega, torque, a_x, load, speed, self.axle,
                                             self.settings.wheels, self.settings.kalman)
        return rate


def make_filter(static_load: float = LOAD, **changes) -> Wheel:
    """A filter before its first sample with the default settings but `changes` (ObserverSettings' names), on
    VEHICLE with its rear axle's static load `static_load` [N], where SIGMA holds."""
    return Wheel(ObserverSettings.from_values(**changes),
                 vehicle=SimpleNamespace(**{**vars(VEHICLE), "m": static_load / GRAVITY}))


def tyre_mode() -> tuple[float, float]:
    """w_n [rad/s] and zeta of the model's tyre mode (section 4.7)."""
    w_n = math.sqrt(SLIP_STIFFNESS * LOAD * R_W * R_W / (SIGMA * I_W))
    return w_n, SPEED / SIGMA / (2.0 * w_n)


def test_without_measurements_a_torque_step_follows_the_tyre_mode_in_closed_form():
    """F after a torque step, the wheel speed held (no measurement): the damped second-order
    response F = u + (F0 - u) exp(-zeta w_n t) (cos w_d t + zeta w_n / w_d sin w_d t)."""
    wheel = make_filter(hold_max=1.0)  # every frame of the 0.6 s held (the settings take at most 10 s)
    h, torque = 1e-3, -10000.0
    wheel.step(0.0, 30.0, 0.0, 0.0, LOAD, SPEED)       # F0 = 0
    w_n, zeta = tyre_mode()
    w_d = w_n * math.sqrt(1.0 - zeta * zeta)
    u = torque / R_W
    errors = []
    for k in range(1, 601):
        wheel.step(h, 30.0, torque, 0.0, LOAD, SPEED)   # the same speed again: a held frame
        t = k * h
        exact = u - u * math.exp(-zeta * w_n * t) * (math.cos(w_d * t) + zeta * w_n / w_d * math.sin(w_d * t))
        errors.append(abs(wheel.state.x[1] - exact))
    assert 0.1 < zeta < 1.0  # the case is the lightly damped one of the bundled trucks
    assert max(errors) < 0.01 * abs(u)
    assert wheel.state.x[1] == pytest.approx(u, rel=1e-3)  # settled after 0.6 s


def test_at_a_steady_acceleration_it_gives_the_quasi_static_force():
    """omega ramping at a_x / r_w with a constant torque: F -> T / r_w - I_w a_x / r_w^2 and
    domega/dt -> a_x / r_w."""
    wheel = make_filter()
    h, torque, a_x = 0.01, 3000.0, 0.8
    F = torque / R_W - I_W * a_x / R_W ** 2
    omega0 = 20.0
    wheel.step(0.0, omega0, torque + 500.0, a_x, LOAD, SPEED)  # starts 980 N off
    for k in range(1, 301):
        t = k * h
        omega = omega0 + a_x / R_W * math.floor(t / 0.02 + 1e-9) * 0.02  # 20 ms frames, held between
        rate = wheel.step(h, omega, torque, a_x, LOAD, SPEED)
    assert wheel.state.x[1] == pytest.approx(F, rel=1e-3)
    assert rate == pytest.approx(a_x / R_W, rel=1e-2)


def test_an_accelerometer_offset_is_learnt_as_the_model_offset():
    """a_x read 0.5 m/s2 high (a 5 % grade, a sensor offset): the offset state takes
    I_w 0.5 / r_w^2 and F stays the true one."""
    wheel = make_filter()
    h, torque, a_x, offset = 0.01, 3000.0, 0.8, 0.5
    F = torque / R_W - I_W * a_x / R_W ** 2
    omega0 = 20.0
    wheel.step(0.0, omega0, torque, a_x + offset, LOAD, SPEED)
    for k in range(1, 1001):
        omega = omega0 + a_x / R_W * math.floor(k * h / 0.02 + 1e-9) * 0.02
        wheel.step(h, omega, torque, a_x + offset, LOAD, SPEED)
    assert wheel.state.x[1] == pytest.approx(F, rel=1e-3)
    assert wheel.state.x[3] == pytest.approx(I_W * offset / R_W ** 2, rel=2e-2)


def simulate_wheel(times: np.ndarray, torque: np.ndarray, dt: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """A wheel on a tyre with first-order slip relaxation at a constant ground speed (the model of
    section 4.7 exactly, fine explicit steps): omega [rad/s] and F [N] at `times`."""
    omega, force = SPEED / R_W, 0.0
    C = SLIP_STIFFNESS * LOAD
    out_omega, out_force, t, k = [], [], 0.0, 0
    for t_sample, T in zip(times, torque):
        while t < t_sample - 1e-12:
            omega += dt * (T - R_W * force) / I_W
            force += dt * (C / SIGMA * (omega * R_W - SPEED) - SPEED / SIGMA * force)
            t += dt
        out_omega.append(omega)
        out_force.append(force)
    return np.array(out_omega), np.array(out_force)


def test_after_a_torque_step_it_tracks_the_force_the_differentiator_lags():
    """A brake step on the simulated wheel, its speed in 20 ms frames quantised to 1/256 km/h:
    the filter's force error is a fraction of the super-twisting differentiator's (section 4.2)."""
    times = np.arange(0.0, 1.5, 0.01)
    torque = np.where(times >= 0.5, -8000.0, 0.0)
    omega, force = simulate_wheel(times, torque)
    step = 1.0 / 256.0 / 3.6 / R_W    # rad/s, the CAN resolution
    frames = np.round(omega[(np.arange(times.size) // 2) * 2] / step) * step
    wheel = make_filter()
    # the default settings' gains and lead, the rear wheel's channel
    differentiator_settings = ObserverSettings.from_values(observer=Observer.SUPER_TWISTING, lead_compensation=True)
    differentiator = SlidingModeState()
    filtered, differentiated, h = [], [], 0.0
    for k, t in enumerate(times):
        h = 0.0 if k == 0 else t - times[k - 1]
        rate = wheel.step(h, frames[k], torque[k], 0.0, LOAD, SPEED)
        filtered.append((torque[k] - I_W * rate) / R_W)
        differentiator = sliding_mode_step(differentiator, h, (0.0, 0.0, frames[k]), (0.0, 0.0, 0.0),
                                           differentiator_settings)
        differentiated.append((torque[k] - I_W * differentiator.derivative[2]) / R_W)
    after = times >= 0.5
    filter_error = np.sqrt(np.mean((np.array(filtered) - force)[after] ** 2))
    differentiator_error = np.sqrt(np.mean((np.array(differentiated) - force)[after] ** 2))
    peak = np.abs(force).max()
    assert filter_error < 0.03 * peak
    assert filter_error < 0.5 * differentiator_error


def torque_steps_through(vehicle, checked: bool) -> tuple[float, float]:
    """The simulated wheel (the model of VEHICLE's rear tyre) braked at 0.5 s and driven at 1.2 s, its speed in
    20 ms frames at the CAN resolution, filtered on `vehicle`'s tyre: (RMS force error after the first step [N],
    mean model fit); `checked` False holds the model fit at 1 (no check)."""
    times = np.arange(0.0, 2.0, 0.01)
    torque = np.where(times >= 0.5, -8000.0, 0.0) + np.where(times >= 1.2, 12000.0, 0.0)
    omega, force = simulate_wheel(times, torque)
    step = 1.0 / 256.0 / 3.6 / R_W    # rad/s, the CAN resolution
    frames = np.round(omega[(np.arange(times.size) // 2) * 2] / step) * step
    wheel = Wheel(ObserverSettings(), vehicle=vehicle)
    estimate, fit = [], []
    for k, t in enumerate(times):
        rate = wheel.step(0.0 if k == 0 else t - times[k - 1], frames[k], torque[k], 0.0, LOAD, SPEED)
        if not checked:
            wheel.state = wheel.state._replace(model_fit=1.0)
        estimate.append((torque[k] - I_W * rate) / R_W)
        fit.append(wheel.state.model_fit)
    after = times >= 0.5
    return float(np.sqrt(np.mean((np.array(estimate) - force)[after] ** 2))), float(np.mean(fit))


def test_the_filter_checks_its_tyre_model_on_its_own_innovations():
    """Section 4.7: the wheel speed's normalised innovation squared, averaged over MODEL_FIT_WINDOW, stays at or
    below 1 where the model is the wheel's (its process noise then as set: the force error within 1 % of the
    unchecked filter's), and rises far over it where the filter is told a tyre three times too stiff or too soft
    (measured: 0.5 against 28 and 12), which takes the model's noise up by as much."""
    fits_error, fits = torque_steps_through(VEHICLE, True)
    assert fits < 1.0
    assert fits_error == pytest.approx(torque_steps_through(VEHICLE, False)[0], rel=0.01)
    for wrong in (3.0, 1.0 / 3.0):
        told = SimpleNamespace(**{**vars(VEHICLE), "tyre_slip_stiffness_r": SLIP_STIFFNESS * wrong})
        assert torque_steps_through(told, True)[1] > 5.0


def test_the_model_fit_is_the_innovations_mean_over_its_window():
    # an exponential mean: a frame MODEL_FIT_WINDOW or more after the last replaces it, a sooner one moves it by
    # its share of the window; the model's noise grows with it only over 1
    window = MODEL_FIT_WINDOW
    assert innovation_fit(1.0, 3.0, 1.0, window, window) == 9.0
    assert innovation_fit(1.0, 3.0, 1.0, 5.0 * window, window) == 9.0
    assert innovation_fit(1.0, 3.0, 9.0, 0.25 * window, window) == pytest.approx(1.0)
    assert innovation_fit(2.0, 0.0, 1.0, 0.5 * window, window) == pytest.approx(1.0)
    assert (fit_scale(0.2), fit_scale(1.0), fit_scale(7.5)) == (1.0, 1.0, 7.5)


def test_a_held_frame_is_predicted_not_measured():
    wheel = make_filter()
    wheel.step(0.0, 20.0, 1000.0, 0.0, LOAD, SPEED)
    wheel.step(0.01, 20.01, 1000.0, 0.0, LOAD, SPEED)
    P_after_measurement = wheel.state.P[0]
    wheel.step(0.01, 20.01, 1000.0, 0.0, LOAD, SPEED)  # repeated: held
    assert wheel.state.P[0] > P_after_measurement  # grown by the prediction, no measurement taken
    assert wheel.state.held_time == pytest.approx(0.01)


def test_state_round_trip_continues_identically():
    """The state is all there is: saved as its flat vector of floats (what the FMUs serialise) and
    restored into a second filter, it continues exactly as the first."""
    a = make_filter()
    rng = np.random.default_rng(3)
    for k in range(50):
        a.step(0.0 if k == 0 else 0.01, 20.0 + 0.01 * rng.standard_normal(), 2000.0, 0.3, LOAD, SPEED)
    b = Wheel(a.settings, unflatten(WheelFilterState(), flatten(a.state)))
    assert b.state == a.state
    for k in range(50):
        omega, torque = 20.0 + 0.01 * rng.standard_normal(), 2000.0 * rng.random()
        load = LOAD * (0.7 + 0.6 * rng.random())  # the last load is state too (section 4.8)
        assert a.step(0.01, omega, torque, 0.2, load, SPEED) == b.step(0.01, omega, torque, 0.2, load, SPEED)
    assert flatten(a.state) == flatten(b.state)


def test_covariance_stays_symmetric_and_positive():
    """P is kept as its upper triangle (`kalman.packed_index`), so the whole matrix is symmetric by
    construction; it stays positive definite."""
    wheel = make_filter()
    rng = np.random.default_rng(5)
    for k in range(2000):
        wheel.step(0.0 if k == 0 else 0.01, 20.0 + 0.01 * rng.standard_normal(), 5000.0 * rng.standard_normal(),
                   rng.standard_normal(), LOAD * (0.5 + rng.random()), 30.0 * rng.random())
    assert len(wheel.state.P) == STATE_COUNT * (STATE_COUNT + 1) // 2  # no lower triangle to drift from the upper one
    P = np.array([[wheel.state.P[packed_index(STATE_COUNT, i, j)] for j in range(STATE_COUNT)]
                  for i in range(STATE_COUNT)])
    assert np.array_equal(P, P.T)
    assert np.all(np.linalg.eigvalsh(P) > 0.0)


def test_no_load_means_no_tyre_stiffness_and_the_filter_stays_bounded():
    """A load <= 0 must not turn the tyre mode unstable (the estimator's wheel loads are at least a share
    of the static ones, > 0, but the filter takes any): the model keeps no stiffness, the force does not
    follow the load (section 4.8), and the wheel speed still pins the force."""
    wheel = make_filter()
    wheel.step(0.0, 20.0, 1000.0, 0.0, -5.0e4, SPEED)
    for k in range(3000):
        rate = wheel.step(0.01, 20.0, 1000.0, 0.0, -5.0e4, SPEED)
    assert all(math.isfinite(v) for v in wheel.state.x + wheel.state.P)
    assert wheel.state.x[1] == pytest.approx(1000.0 / R_W, rel=1e-3)  # a constant wheel speed: F = T / r_w
    assert abs(rate) < 1e-3


@pytest.mark.parametrize("bad", [dict(q_wheel_model=0.0), dict(noise_T=-1.0), dict(noise_omega=0.0),
                                 dict(hold_max=-0.1)])
def test_settings_must_be_positive(bad):
    """The settings' range check refuses each of the filter's settings <= 0 (hold_max < 0)."""
    (name, value), = bad.items()
    with pytest.raises(ParameterError, match=f"parameter '{name}' = {value:g} .*is out of range"):
        make_filter(**bad)


def load_modulated_force(t: float, mean_force: float, depth: float, frequency: float, w_n2: float, d: float):
    """F [N] and omega - omega_mean [rad/s] of the linearised wheel and tyre (section 4.8) at a steady torque,
    the axle load F_z = LOAD (1 + depth sin(W t)): dF/dt = (dF_z/dt / F_z) F + G, dG/dt = w_n^2 (u - F) - d G,
    I_w domega/dt = T - r_w F, whose periodic response is dF = mean_force depth Im(H e^{jWt}),
    H = jW (jW + d) / (w_n^2 - W^2 + j d W), and domega = -(r_w / I_w) dF / (jW)."""
    W = 2.0 * math.pi * frequency
    H = 1j * W * (1j * W + d) / (w_n2 - W * W + 1j * d * W)
    phasor = mean_force * depth * H * complex(math.cos(W * t), math.sin(W * t))
    return mean_force + phasor.imag, (-(R_W / I_W) * phasor / (1j * W)).imag


def load_following_error(h: float, frame: float, depth: float, follows: bool) -> float:
    """RMS of the filter's F error over the RMS of the closed form's swing (`load_modulated_force`), after
    1 s: the road truck's empty rear axle (tyre mode near 7 Hz) under a steady drive torque, its load
    swinging by `depth` at 10 Hz (the wheel hop on a rough road), the closed-form wheel speed in CAN frames
    of `frame` [s], steps of h [s]; the filter takes the load at each step (`follows`) or the static one."""
    load, speed, frequency = 4.1e4, 20.0, 10.0   # N, m/s, Hz
    torque, omega_mean = 1000.0, speed / R_W     # N.m, rad/s
    mean_force = torque / R_W
    w_n2 = SLIP_STIFFNESS * load * R_W * R_W / (SIGMA * I_W)
    wheel = make_filter(static_load=load)
    held_omega, swing, error = omega_mean, [], []
    for k in range(round(3.0 / h) + 1):
        t = k * h
        force, d_omega = load_modulated_force(t, mean_force, depth, frequency, w_n2, speed / SIGMA)
        if k % round(frame / h) == 0:
            held_omega = omega_mean + d_omega
        wheel_load = load * (1.0 + depth * math.sin(2.0 * math.pi * frequency * t)) if follows else load
        wheel.step(0.0 if k == 0 else h, held_omega, torque, 0.0, wheel_load, speed)
        if t >= 1.0:
            swing.append(force - mean_force)
            error.append(wheel.state.x[1] - force)
    return math.sqrt(np.mean(np.square(error))) / math.sqrt(np.mean(np.square(swing)))


def test_the_tyre_force_follows_the_wheel_load_as_the_linearised_tyre_does():
    """Section 4.8. At 1 ms steps and a small swing the filter's F is the linearised closed form's within
    its own process noise (measured 0.026 of the swing); at the FMU's 10 ms steps, the 20 ms wheel-speed
    frames and a 30 % swing it still follows it (0.18), where at the static load it cannot (0.81: it sees
    the swing only through the wheel speed's frames)."""
    assert load_following_error(0.001, 0.001, 0.05, True) < 0.05
    assert load_following_error(0.01, 0.02, 0.3, True) < 0.25
    assert load_following_error(0.01, 0.02, 0.3, False) > 0.6


def test_the_filters_load_is_the_dynamic_one_above_a_share_of_the_static_one():
    """An estimated dynamic load near or below zero (a wheel that lifts, or the estimate's error) takes the
    floor, so that the ratio of section 4.8 stays defined and bounded."""
    assert wheel_filter_load(6.0e4, 5.0e4) == 6.0e4
    assert wheel_filter_load(-2.0e3, 5.0e4) == MIN_LOAD_SHARE * 5.0e4
    assert wheel_filter_load(1e-9, 5.0e4) == MIN_LOAD_SHARE * 5.0e4


def test_the_relaxation_length_follows_the_axle_load(road_truck):
    # sigma = C / c_x with C = c F_z: at half the static load the tyre relaxes over half the length, and its
    # mode's w_n^2 = c F_z r_w^2 / (sigma I_w) keeps its value; without a load the parameters' own
    axle = wheel_axle_constants(road_truck, 0)
    static = road_truck.m * 9.81 * road_truck.front_axle_share  # N, the front axle's
    assert axle.static_load == pytest.approx(static, rel=1e-12)
    own = tuple(axle[2:])
    half = wheel_constants_at_load(axle, 0.5 * static)
    assert half[4] == pytest.approx(2.0 * axle.inverse_sigma, rel=1e-12)
    assert half[3] * (0.5 * static) == pytest.approx(axle.stiffness_per_load * static, rel=1e-12)
    assert wheel_constants_at_load(axle, static) == pytest.approx(own, rel=1e-15)
    assert wheel_constants_at_load(axle, 0.0) == own
