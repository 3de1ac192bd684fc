"""The multibody reference plant (MuJoCo, TMeasy; docs/method.md section 6.2.1): statics, cornering,
drive and brake, a rough road, save and restore, the FMU in FMPy, bad settings, the data sheets."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from multibody_plant.parameters import data_sheet
from multibody_plant.plant import MultibodyPlant
from multibody_plant.tmeasy import TMeasyTyre
from truck_contract.constants import GRAVITY
from truck_contact_forces.interface import estimator_variables
from truck_contract.parameter_fields import ParameterError
from truck_plant.interface import COMMAND_NAMES
from truck_plant.parameters import data_sheet as own_data_sheet, load_truck, with_payload
from truck_plant.plant import ReferencePlant
from truck_plant.settings import PlantSettings

from conftest import ROOT

CORNERS = ("fl", "fr", "rl", "rr")
STEP = 0.01  # s


def _commands(**given) -> dict[str, float]:
    return {name: float(given.get(name, 0.0)) for name in COMMAND_NAMES}


def _drive(plant, seconds: float, commands: dict[str, float], start: float = 0.0) -> dict[str, float]:
    n = round(seconds / STEP)
    for k in range(n):
        plant.step(start + k * STEP, STEP, commands)
    return plant.outputs(commands)


def _loads(out) -> np.ndarray:
    return np.array([out[f"F_z_{c}_true"] for c in CORNERS])


@pytest.mark.parametrize("vehicle, payload", [("road_truck_18t", 1.0), ("mining_truck_76t", 0.0)])
def test_static_equilibrium(vehicle, payload):
    plant = MultibodyPlant(PlantSettings(vehicle=vehicle, payload_share=payload, initial_speed=0.0))
    weight = plant.truck.truck.vehicle.m * GRAVITY  # N
    for out in (plant.outputs(_commands()), _drive(plant, 1.0, _commands())):
        F_z = _loads(out)
        assert abs(F_z.sum() - weight) < 1e-3 * weight
        assert abs(F_z[0] - F_z[1]) < 1e-6 * weight and abs(F_z[2] - F_z[3]) < 1e-6 * weight
        assert abs(out["roll_angle"]) < 1e-9 and abs(out["a_z_f"]) < 1e-3


def test_steady_cornering_to_the_left():
    plant = MultibodyPlant(PlantSettings(initial_speed=20.0))
    delta = 0.03  # rad, left
    out = _drive(plant, 4.0, _commands(steering_cmd=delta))
    m = plant.truck.truck.vehicle.m
    lateral = out["F_y_r_true"] + out["F_y_f_true"] * np.cos(delta) + out["F_x_f_true"] * np.sin(delta)  # N, body frame
    centripetal = out["speed"] * out["yaw_rate"]  # m/s2, steady state
    assert centripetal > 1.5
    assert lateral == pytest.approx(m * centripetal, rel=0.03)
    F_z = _loads(out)
    assert F_z[1] > F_z[0] + 0.2 * F_z[0] and F_z[3] > F_z[2] + 0.2 * F_z[2]  # the outer (right) wheels loaded
    assert out["roll_angle"] > 0.01  # the body rolls outwards: left side up, positive about x
    assert out["F_s_fr"] > out["F_s_fl"] and out["F_s_rr"] > out["F_s_rl"]


def test_drive_and_brake_forces_and_load_transfer():
    static = _loads(MultibodyPlant(PlantSettings(initial_speed=15.0)).outputs(_commands()))
    drive = _drive(MultibodyPlant(PlantSettings(initial_speed=15.0)), 1.5, _commands(T_drive_r=6000.0))
    brake = _drive(MultibodyPlant(PlantSettings(initial_speed=15.0)), 1.5, _commands(T_brake_f=4000.0, T_brake_r=6000.0))
    assert drive["F_x_r_true"] > 0.9 * 6000.0 / 0.53 * 0.9 and abs(drive["F_x_f_true"]) < 600.0
    assert drive["a_x"] > 0.3
    assert brake["F_x_f_true"] < -5000.0 and brake["F_x_r_true"] < -8000.0 and brake["a_x"] < -0.6
    front, rear = slice(0, 2), slice(2, 4)
    assert _loads(drive)[rear].sum() > static[rear].sum() + 1000.0  # accelerating: load to the rear
    assert _loads(brake)[front].sum() > static[front].sum() + 2000.0  # braking: load to the front


@pytest.mark.parametrize("road_class", [0, 3])
def test_restored_state_continues_bitwise(road_class):
    settings = PlantSettings(sensor_profile=2, sensor_seed=7, initial_speed=18.0, road_class=road_class, road_seed=4)
    commands = _commands(steering_cmd=0.02, T_drive_r=2000.0)
    plant = MultibodyPlant(settings)
    _drive(plant, 0.5, commands)
    saved = plant.get_state()
    first = _drive(plant, 0.3, commands, start=0.5)
    other = MultibodyPlant(settings)
    other.set_state(saved)
    assert other.get_state() == saved
    again = _drive(other, 0.3, commands, start=0.5)
    assert again == first
    assert plant.get_state() == other.get_state()
    with pytest.raises(ValueError, match="fewer values"):
        other.set_state(saved[:-1])


def test_rough_road_loads_vary_as_on_the_own_plant():
    """ISO 8608 class C, the same road and seed: the wheel loads vary about their static values by an RMS of
    the own plant's order (the two trucks differ in tyres, suspension and structure, not in the road)."""
    settings = PlantSettings(road_class=3, road_seed=2, initial_speed=22.2)
    rms = {}
    for plant in (MultibodyPlant(settings), ReferencePlant(settings)):
        loads = []
        for k in range(200):
            plant.step(k * STEP, STEP, _commands())
            if k >= 50:  # after the start's transient
                loads.append(_loads(plant.outputs(_commands())))
        rms[type(plant).__name__] = np.std(loads, axis=0)  # N, per wheel position
    multibody, own = rms["MultibodyPlant"], rms["ReferencePlant"]
    message = f"wheel-load RMS [N] fl, fr, rl, rr: multibody {np.round(multibody)}, own plant {np.round(own)}"
    assert np.all(multibody > 0.5 * own) and np.all(multibody < 2.0 * own), message
    assert np.all(multibody > 2000.0), message  # a class C road at 80 km/h shakes the loads by several kN


def test_same_outputs_as_the_own_plant():
    """Both plants give the same set of outputs (names), so that either connects to the estimator."""
    assert set(MultibodyPlant().outputs(_commands())) == set(ReferencePlant().outputs(_commands()))


@pytest.mark.parametrize("given, reason", [
    ({"mode": 2}, "only mode 1 \\(dynamics\\); prescribed_forces is the own plant's"),
])
def test_bad_settings_refused(given, reason):
    with pytest.raises(ParameterError, match=reason):
        MultibodyPlant(PlantSettings(**given))


def test_tmeasy_characteristic():
    """The TMeasy curve meets its data: slope dF0 at zero slip, F_M at s_M, F_S beyond s_S (nominal load)."""
    tyre = TMeasyTyre.load("tmeasy_315_80R22_5")
    load = np.array([tyre.nominal_load])
    c = tyre.longitudinal
    F_x = lambda s: tyre.steady_forces(load, np.array([s]), np.array([0.0]))[0][0]  # noqa: E731
    assert F_x(1e-5) / 1e-5 == pytest.approx(c.dF0[0], rel=1e-3)
    assert F_x(c.s_M[0]) == pytest.approx(c.F_M[0], rel=1e-9)
    assert F_x(1.5) == pytest.approx(c.F_S[0], rel=1e-9)
    assert F_x(-0.05) == pytest.approx(-F_x(0.05))
    F_y = tyre.steady_forces(np.array([2.0 * tyre.nominal_load]), np.array([0.0]), np.array([tyre.lateral.s_M[1]]))[1]
    assert F_y[0] == pytest.approx(tyre.lateral.F_M[1], rel=1e-9)


CHILD = """
import json, sys
import numpy as np
from fmpy import simulate_fmu
t = np.arange(0.0, 1.5, 0.01)
names = {names}
rows = [(ti, 0.03 * (ti > 0.5), 0.0, 1500.0, 0.0, 0.0) for ti in t]
commands = np.array(rows, dtype=[("time", float)] + [(n, float) for n in names])
result = simulate_fmu(sys.argv[1], input=commands, step_size=0.01, stop_time=1.5,
                      start_values={{"vehicle": "road_truck_18t", "initial_speed": 15.0}})
print(json.dumps({{name: [float(v) for v in result[name]] for name in result.dtype.names}}))
"""


def test_fmu_in_fmpy_gives_the_core_outputs(multibody_plant_fmu):
    child = subprocess.run([sys.executable, "-c", CHILD.format(names=list(COMMAND_NAMES)), str(multibody_plant_fmu)],
                           capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert child.returncode == 0, child.stderr[-2000:]
    fmu = json.loads(child.stdout.splitlines()[-1])
    plant = MultibodyPlant(PlantSettings(initial_speed=15.0))
    out = plant.outputs(_commands(T_drive_r=1500.0))
    for k, t in enumerate(fmu["time"]):
        if k:  # FMPy records after each step the outputs at its end, of the commands held over it
            previous = fmu["time"][k - 1]
            commands = _commands(steering_cmd=0.03 * (previous > 0.5), T_drive_r=1500.0)
            plant.step(previous, t - previous, commands)
            out = plant.outputs(commands)
        for name in ("F_y_f_true", "F_z_rr_true", "a_y", "F_s_fl", "yaw_angle"):
            assert fmu[name][k] == pytest.approx(out[name], rel=1e-9, abs=1e-9), (name, t)
    assert fmu["F_y_f_true"][-1] > 5000.0


CHILD_BAD = """
import sys
from fmpy import simulate_fmu
try:
    simulate_fmu(sys.argv[1], stop_time=0.1, start_values={"mode": 2})
except Exception as exc:
    print("refused:", exc)
"""


def test_fmu_refuses_prescribed_forces(multibody_plant_fmu):
    child = subprocess.run([sys.executable, "-c", CHILD_BAD, str(multibody_plant_fmu)], capture_output=True,
                           text=True, timeout=120, cwd=ROOT)
    assert child.returncode == 0, child.stderr[-2000:]
    assert "refused:" in child.stdout
    assert "only mode 1 (dynamics)" in child.stdout + child.stderr


@pytest.mark.parametrize("vehicle", ["road_truck_18t", "mining_truck_76t"])
@pytest.mark.parametrize("payload", [1.0, 0.0])
def test_data_sheet_of_the_multibody_truck(vehicle, payload):
    """Finite, admitted by the estimator FMU, each a value the vehicle set does not have, and stated from the
    plant's own data: the spring frequency from the MJCF's spring stiffness and the sprung corner mass."""
    sheet = data_sheet(vehicle, payload)
    ranges = {v.name: (v.minimum, v.maximum) for v in estimator_variables() if v.causality == "parameter"}
    assert {"spring_frequency_f", "roll_lever", "body_roll_frequency", "f_rr"} <= set(sheet)
    assert not {"h_rc_f", "h_rc_r", "l_s_f", "l_s_r"} & set(sheet)  # the springs sit at the set's spring track
    own = with_payload(load_truck(vehicle), payload).vehicle
    for name, value in sheet.items():
        low, high = ranges[name]
        assert math.isfinite(value) and (low is None or value >= low) and (high is None or value <= high), (name, value)
        assert value != getattr(own, name), name
    plant = MultibodyPlant(PlantSettings(vehicle=vehicle, payload_share=payload))
    for tag, axle in (("f", plant.truck.front), ("r", plant.truck.rear)):
        tendon = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_TENDON, f"spring_{tag}l")
        k = plant.model.tendon_stiffness[tendon]  # N/m, one spring as MuJoCo has it
        corner_mass = axle.spring_preload / GRAVITY  # kg, the sprung mass on one spring
        assert sheet[f"spring_frequency_{tag}"] == pytest.approx(math.sqrt(k / corner_mass) / (2.0 * math.pi),
                                                                 rel=1e-9)
    assert sheet["f_rr"] == plant.truck.tyre.rolling_resistance
    assert sheet["I_y_s"] == plant.model.body_inertia[plant.sprung][1]
    # the tyres' slip stiffness over the load: the steady characteristic's slope at a small slip, per tyre
    for tag, axle in (("f", plant.truck.front), ("r", plant.truck.rear)):
        load, slip = axle.wheel_load / axle.tyres, 1e-6
        slope = plant.truck.tyre.steady_forces(load, slip, 0.0)[0] / slip / load
        assert sheet[f"tyre_slip_stiffness_{tag}"] == pytest.approx(float(slope), rel=1e-4)
        assert 0.0 < sheet[f"tyre_relaxation_length_{tag}"] < 2.0
    assert sheet.get("twin_spacing_r", own.twin_spacing_r) == plant.truck.data.twin_spacing


def test_data_sheet_of_the_own_truck_is_its_vehicle_set():
    """The own plant states no values beside its vehicle set: laden the set states its values (rounded), and
    `with_payload` moves them for the empty truck within the same rounding (1 %)."""
    for vehicle in ("road_truck_18t", "mining_truck_76t"):
        for payload in (1.0, 0.0):
            assert own_data_sheet(vehicle, payload) == {}
            truck = with_payload(load_truck(vehicle), payload)
            v = truck.vehicle
            assert v.body_roll_frequency == pytest.approx(truck.body_roll_frequency, rel=0.01)
            assert (v.spring_frequency_f, v.spring_frequency_r) == pytest.approx(truck.spring_frequencies, rel=0.01)
            assert v.roll_lever == pytest.approx(truck.roll_lever, rel=0.01)
    with pytest.raises(ParameterError, match="payload_share"):
        own_data_sheet("road_truck_18t", 2.0)
    with pytest.raises(ParameterError, match="vehicle"):
        data_sheet("bus_12t", 1.0)
