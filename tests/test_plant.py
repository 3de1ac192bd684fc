"""Physics checks of the reference plant core (no FMI): statics, tyres, cornering, integrator; its flat state."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from truck_plant.dynamics import Commands, MotionState, TruckPlantModel
from truck_contract.codes import RoadClass, SensorProfile
from truck_contract.constants import GRAVITY
from truck_contract.signals import INPUT_NAMES
from truck_contract.vehicle_model import wheel_difference_moment
from truck_contract.parameter_fields import ParameterError
from truck_plant.parameters import load_truck, with_payload
from truck_plant.plant import ReferencePlant
from truck_plant.road import ISO8608_G0, N0, RoadProfile
from truck_plant.sensors import HELD_SIGNALS, SensorModel, realistic_signals
from truck_plant.settings import PlantSettings


@pytest.fixture(scope="module", params=["road_truck_18t", "mining_truck_76t"])
def truck(request):
    return load_truck(request.param)


def test_static_wheel_loads_sum_to_the_weight(truck):
    model = TruckPlantModel(truck)
    model.reset(0.0)
    exact, truth, _ = model.measure(Commands())
    loads = [truth[f"F_z_{c}_true"] for c in ("fl", "fr", "rl", "rr")]
    assert sum(loads) == pytest.approx(truck.vehicle.m * GRAVITY, rel=1e-12)
    front, rear = truck.vehicle.static_wheel_loads()
    assert loads == pytest.approx([front, front, rear, rear], rel=1e-12)
    # and at rest nothing moves: all accelerations vanish
    assert np.abs(model.derivative(model.state, Commands())).max() < 1e-9


def test_tyre_forces_saturate_at_the_friction_limit(truck):
    tyre = truck.tyre
    F_z = tyre.nominal_load
    mu_x, mu_y = tyre.friction(F_z)
    slips = np.linspace(-1.0, 1.0, 401)
    F_x, _ = tyre.forces(F_z, slips, 0.0)
    _, F_y = tyre.forces(F_z, 0.0, slips)
    assert np.abs(F_x).max() <= mu_x * F_z * (1 + 1e-9) and np.abs(F_x).max() >= 0.95 * mu_x * F_z
    assert np.abs(F_y).max() <= mu_y * F_z
    # combined slip stays inside the friction ellipse
    k, a = np.meshgrid(slips, slips)
    F_x, F_y = tyre.forces(F_z, k, a)
    assert ((F_x / (mu_x * F_z)) ** 2 + (F_y / (mu_y * F_z)) ** 2).max() <= 1.0 + 1e-9
    # sign conventions: traction for positive slip, force against the sliding direction
    assert tyre.forces(F_z, 0.05, 0.0)[0] > 0 and tyre.forces(F_z, 0.0, 0.05)[1] < 0


def steady_cornering(truck, speed, delta, duration=8.0, forces=False):
    """The plant's exact estimator inputs and its states after `duration` [s] at `delta` [rad] and the torque
    that holds about `speed` [m/s]; with `forces`, the true forces [N] by name too."""
    model = TruckPlantModel(truck)
    model.reset(speed)
    v = truck.vehicle
    resistance_torque = (truck.tyre.rolling_resistance * v.m * GRAVITY
                         + 0.5 * truck.plant.air_density * truck.plant.CdA * speed ** 2) * v.r_w_r
    for _ in range(int(duration / 0.01)):
        model.step(0.01, Commands(delta=delta, T_drive_r=resistance_torque))
    exact, truth, states = model.measure(Commands(delta=delta, T_drive_r=resistance_torque))
    if forces:
        return exact, states, {name.removesuffix("_true"): value for name, value in truth.items()}
    return exact, states


def test_the_rolling_resistance_of_the_outer_wheels_is_the_yaw_moment_the_estimator_takes(truck):
    # section 5.2: in a steady turn the yaw moment the axles' lateral forces leave over is the wheels' own
    # (their rolling resistances at their loads, the twins' scrub, the steered wheels' unequal lateral forces);
    # with the tyres' rolling resistance it grows by f_rr (l_t_f cos(delta) (F_z_fl - F_z_fr) + l_t_r (F_z_rl -
    # F_z_rr)) at the plant's own wheel loads (measured: 0.3 % off on the road truck)
    v, delta = truck.vehicle, 0.05
    leftover, rolling = [], []
    for f_rr in (truck.tyre.rolling_resistance, 0.0):
        plant = dataclasses.replace(truck, tyre=dataclasses.replace(truck.tyre, rolling_resistance=f_rr))
        _, _, F = steady_cornering(plant, 12.0, delta, forces=True)
        front_y = F["F_x_f"] * np.sin(delta) + F["F_y_f"] * np.cos(delta)
        leftover.append(-(v.l_f * front_y - v.l_r * F["F_y_r"]))
        loads = (F["F_z_fl"], F["F_z_fr"], F["F_z_rl"], F["F_z_rr"])
        rolling.append(wheel_difference_moment(f_rr, v.l_t_f, v.l_t_r, delta, 0.0, *loads))
    assert rolling[0] < -100.0 and rolling[1] == 0.0  # N.m, against the turn
    assert leftover[0] - leftover[1] == pytest.approx(rolling[0], rel=0.03)


def test_steady_cornering_agrees_with_the_linear_bicycle_model():
    # delta = L / R + K_us a_y at small a_y, with K_us = (m / L) (l_r / C_f - l_f / C_r) and the
    # axle cornering stiffnesses C of the Magic Formula at the static loads, plus the rear twin tyres'
    # scrub: a pair s apart on one hub rolls at one speed while its contacts move at v -+ r s / 2, a yaw
    # moment -c r / v with c = C_x s^2 / 4 (C_x the axle's four tyres' slip stiffness), which adds
    # c (1 / C_f + 1 / C_r) / (v^2 L) to K_us. K_us is a small
    # difference of two slip angles, so second-order effects weigh: the rolling-resistance
    # moments of the laterally loaded outer wheels make a yaw moment that adds about 10 %
    # understeer. Without rolling resistance the plant must agree to 3 %, with it to 15 %.
    base = load_truck("road_truck_18t")
    v, p = base.vehicle, base.plant
    front, rear = v.static_wheel_loads()
    C_f = 2 * p.tyres_front * base.tyre.cornering_stiffness(front / p.tyres_front)
    C_r = 2 * p.tyres_rear * base.tyre.cornering_stiffness(rear / p.tyres_rear)
    slip = 1e-6
    C_x = 2 * p.tyres_rear * base.tyre.forces(rear / p.tyres_rear, slip, 0.0)[0] / slip  # N, the rear axle's
    scrub = C_x * v.twin_spacing_r ** 2 / 4.0  # N.m2
    assert p.tyres_rear == 2 and scrub > 0.0
    K_us_linear = v.m / v.wheelbase * (v.l_r / C_f - v.l_f / C_r)  # rad / (m/s2)
    assert K_us_linear > 0  # an understeering truck
    no_rolling_resistance = dataclasses.replace(base, tyre=dataclasses.replace(base.tyre, rolling_resistance=0.0))
    for truck, tolerance in ((no_rolling_resistance, 0.03), (base, 0.15)):
        for speed in (12.0, 20.0):
            delta = 0.006
            exact, states = steady_cornering(truck, speed, delta)
            a_y = exact["yaw_rate"] * states["speed"]
            assert a_y < 0.5  # small lateral acceleration
            K_us = (delta - v.wheelbase * exact["yaw_rate"] / states["speed"]) / a_y
            twins = scrub * (1.0 / C_f + 1.0 / C_r) / (states["speed"] ** 2 * v.wheelbase)
            assert K_us == pytest.approx(K_us_linear + twins, rel=tolerance)


def numerical_jacobian(model, y, commands, eps=1e-6):
    f0 = model.derivative(y, commands)
    J = np.empty((y.size, y.size))
    for i in range(y.size):
        dy = np.zeros_like(y)
        dy[i] = eps * max(1.0, abs(y[i]))
        J[:, i] = (model.derivative(y + dy, commands) - f0) / dy[i]
    return J


@pytest.mark.parametrize("speed", [3.0, 22.0])
def test_rk4_substep_is_inside_the_stability_region(truck, speed):
    # Stability of the fixed-step integrator at any communication step: the sub-step is at most
    # max_substep, and the stiffest eigenvalue times it must stay well inside RK4's real-axis
    # limit 2.785 (and its imaginary-axis limit 2.83).
    model = TruckPlantModel(truck)
    model.reset(speed)
    commands = Commands(delta=0.03, T_drive_r=2000.0)
    for _ in range(200):
        model.step(0.01, commands)
    eigenvalues = np.linalg.eigvals(numerical_jacobian(model, model.state, commands))
    assert np.abs(eigenvalues).max() * model.max_substep < 1.0
    assert eigenvalues.real.max() < 1e-6 or abs(eigenvalues.real.max()) < 1e-3  # no unstable mode


def test_plant_trajectory_does_not_depend_on_the_communication_step():
    truck = load_truck("road_truck_18t")
    finals = []
    for h in (0.001, 0.01):
        model = TruckPlantModel(truck)
        model.reset(20.0)
        for k in range(int(round(3.0 / h))):
            model.step(h, Commands(delta=0.02 if k * h >= 1.0 else 0.0, T_drive_r=1500.0))
        finals.append(model.state.copy())
    np.testing.assert_allclose(finals[0][4:7], finals[1][4:7], rtol=0, atol=2e-3)  # v_x, v_y, r


def test_iso8608_profile_has_the_class_variance():
    road = RoadProfile(RoadClass.C, seed=3)
    expected = ISO8608_G0[RoadClass.C] * N0 ** 2 * (1 / 0.011 - 1 / 2.83)  # integral of G0 (n/n0)^-2 over the band
    assert road.variance() == pytest.approx(expected, rel=0.05)
    s = np.linspace(0.0, 5000.0, 200001)
    (left, right), _ = road.height_and_slope(s, s)
    assert np.var(left) == pytest.approx(expected, rel=0.25)
    assert abs(np.corrcoef(left, right)[0, 1]) < 0.3  # independent tracks


def test_realistic_sensors_sample_hold_and_quantise(truck):
    sensors = SensorModel(truck, SensorProfile.REALISTIC, seed=5)
    table = realistic_signals(truck)
    assert set(table) == set(INPUT_NAMES)
    readings = [sensors.measure(k * 0.001, {name: 10.0 + 0.01 * k for name in INPUT_NAMES}) for k in range(200)]
    wheel = np.array([r["omega_f"] for r in readings])
    assert len(np.unique(wheel)) == 10          # HRW every 20 ms over 0.2 s
    assert np.allclose(wheel / table["omega_f"].resolution, np.round(wheel / table["omega_f"].resolution))
    spring = np.array([r["F_s_fl"] for r in readings])
    assert len(np.unique(spring)) == 2          # ASC4 every 100 ms
    again = SensorModel(truck, SensorProfile.REALISTIC, seed=5).measure(0.0, {name: 10.0 for name in INPUT_NAMES})
    assert again == readings[0]


def test_the_lateral_forces_carry_the_bodys_and_the_axles_roll_about_their_joints():
    # on a rough road the axles roll about their joints at the roll centres, d = h_rc - h_a above their CGs:
    # the tyres' lateral forces are m a_y (the accelerometer at the sprung CG) + m_u h_s phi'' + sum m_a d phi_a''
    truck = load_truck("road_truck_18t")
    v = truck.vehicle
    model = TruckPlantModel(truck, RoadProfile(RoadClass.C, 1))
    model.reset(20.0)
    axle_part, residuals = [], []
    for _ in range(150):
        model.step(0.01, Commands())
        dy, exact, true, _ = model.derivative(model.state, Commands(), outputs=True)
        phi_dd = dy[MotionState._fields.index("p")]
        axles = (v.m_a_f * (v.h_rc_f - v.h_a_f) * exact["a_phi_f"] + v.m_a_r * (v.h_rc_r - v.h_a_r) * exact["a_phi_r"])
        total = true["F_y_f_true"] + true["F_y_r_true"]
        residuals.append(total - (v.m * exact["a_y"] + (v.m_a_f + v.m_a_r) * truck.roll_lever * phi_dd + axles))
        axle_part.append(axles)
    assert np.sqrt(np.mean(np.square(axle_part))) > 1000.0  # N: the axles' share is not small there
    assert np.abs(residuals).max() < 1e-6


def test_the_anti_roll_bars_keep_their_stiffness_with_the_payload(truck):
    for share in (0.0, 0.5, 1.3):
        assert with_payload(truck, share).anti_roll_stiffness == pytest.approx(truck.anti_roll_stiffness, rel=1e-12)


def test_the_vehicle_sets_state_the_plant_bodys_roll_frequency(truck):
    # the estimator's body_roll_frequency (spring tracking, method 5.6) is a property of the truck:
    # the bundled set states the plant's, sqrt((K - m_s g h_s) / I) / (2 pi), to its two digits
    assert truck.vehicle.body_roll_frequency == pytest.approx(truck.body_roll_frequency, rel=0.02)


def test_the_vehicle_sets_state_the_plant_springs_frequencies_and_roll_lever(truck):
    # spring_frequency_* (spring tracking, method 5.6) and roll_lever (the lateral balance, 5.2) are
    # properties of the truck: the bundled sets state the plant's to their digits
    assert (truck.vehicle.spring_frequency_f, truck.vehicle.spring_frequency_r) == pytest.approx(
        truck.spring_frequencies, rel=0.01)
    assert truck.vehicle.roll_lever == pytest.approx(truck.roll_lever, rel=0.01)
    # the payload: levelled air springs keep their frequency, the lever follows the plant's
    empty = with_payload(truck, 0.0)
    assert empty.spring_frequencies == pytest.approx(truck.spring_frequencies, rel=1e-12)
    assert empty.vehicle.roll_lever == pytest.approx(empty.roll_lever, rel=0.01)
    assert empty.roll_lever < truck.roll_lever


def test_the_vehicle_sets_state_the_plant_tyres_and_the_payload_moves_them(truck):
    # tyre_slip_stiffness_* and tyre_relaxation_length_* (the wheel filters, method 4.7) are the plant's tyre's at
    # the static loads: the bundled sets state them to their digits, and with_payload moves them to the tyre's at
    # the new loads (its slip stiffness per load rises as the load falls, its relaxation length follows the load)
    for share in (1.0, 0.0, 1.3):
        changed = with_payload(truck, share)
        v = changed.vehicle
        assert (v.tyre_slip_stiffness_f, v.tyre_slip_stiffness_r) == pytest.approx(changed.tyre_slip_stiffness,
                                                                                   rel=0.01)
        assert (v.tyre_relaxation_length_f, v.tyre_relaxation_length_r) == pytest.approx(
            changed.tyre_relaxation_length, rel=0.01)
    empty = with_payload(truck, 0.0)
    assert empty.tyre_relaxation_length[1] < 0.5 * truck.tyre_relaxation_length[1]
    assert empty.tyre_slip_stiffness[1] > truck.tyre_slip_stiffness[1]


def test_the_pitch_inertia_changes_with_the_payload_as_the_yaw_inertia_and_the_plant_needs_one(truck):
    # I_y_s is the vehicle set's (the estimator's spring tracking, method 5.7) and the plant's one pitch inertia
    empty = with_payload(truck, 0.0)
    assert empty.vehicle.I_y_s - truck.vehicle.I_y_s == pytest.approx(empty.vehicle.I_z - truck.vehicle.I_z, rel=1e-12)
    assert 0.0 < empty.vehicle.I_y_s < truck.vehicle.I_y_s
    with pytest.raises(ParameterError, match="the plant needs the vehicle set's 'I_y_s' > 0"):
        dataclasses.replace(truck, vehicle=dataclasses.replace(truck.vehicle, I_y_s=0.0))


@pytest.mark.parametrize("share", [0.0, 0.5])
def test_the_vehicle_sets_state_the_plant_payloads_roll_lever(truck, share):
    # payload_roll_lever (the payload adaptation, method 5.5): the plant's roll lever at any payload is the set's
    # moved by the payload change at that lever, (m_s h_s + dm h_p) / (m_s + dm)
    changed = with_payload(truck, share)
    change = changed.vehicle.m - truck.vehicle.m
    lever = ((truck.sprung_mass * truck.vehicle.roll_lever + change * truck.vehicle.payload_roll_lever)
             / (truck.sprung_mass + change))
    assert lever == pytest.approx(changed.vehicle.roll_lever, rel=0.01)


@pytest.mark.parametrize("mode", [1, 2])
def test_a_restored_plant_continues_bitwise(mode):
    """`get_state` is all the plant carries: a plant of the same settings given it continues alike (both
    modes, realistic sensors: frames held and noise drawn after the restore), and gives it back."""
    settings = PlantSettings(mode=mode, sensor_profile=SensorProfile.REALISTIC, sensor_seed=3, road_class=RoadClass.C)
    commands = {"steering_cmd": 0.03, "T_drive_f": 0.0, "T_drive_r": 3000.0, "T_brake_f": 0.0, "T_brake_r": 0.0}
    plant, restored = ReferencePlant(settings), ReferencePlant(settings)
    for k in range(7):
        plant.step(k * 0.01, 0.01, commands)
        plant.outputs(commands)
    assert set(plant.sensors._held) == set(HELD_SIGNALS)  # every signal a frame sets is in the state
    restored.set_state(plant.get_state())
    assert restored.get_state() == plant.get_state()
    for k in range(7, 37):
        plant.step(k * 0.01, 0.01, commands)
        restored.step(k * 0.01, 0.01, commands)
        assert restored.outputs(commands) == plant.outputs(commands)


def test_the_plant_refuses_tyre_counts_it_does_not_model(truck):
    for front, rear in ((2, 2), (1, 3)):
        with pytest.raises(ParameterError, match="1 front tyre and 1 or 2 rear tyres"):
            dataclasses.replace(truck.plant, tyres_front=front, tyres_rear=rear)
    with pytest.raises(ParameterError, match="'tyres_rear' = 0 must be > 0"):
        dataclasses.replace(truck.plant, tyres_rear=0)
