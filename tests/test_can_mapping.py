"""The J1939 table, the trucks' CAN mappings and the conversions, against hand calculations."""

from __future__ import annotations

import pytest

from truck_contract.parameter_fields import ParameterError
from truck_contract.signals import INPUT_NAMES
from truck_plant.can_mapping import (INPUT_SIGNALS, MESSAGE_INPUTS, estimator_inputs, input_resolution,
                                     load_can_mapping, signal_values, split_percent_torque)
from truck_plant.j1939_profile import MESSAGE_BY_NAME, MESSAGES, frame_id, pgn_of
from truck_plant.parameters import available_trucks


@pytest.fixture(scope="module")
def road():
    return load_can_mapping("road_truck_18t")


def decoded(**values):
    """Every signal of the profile at 0 (the pedal and engine torque too), then `values` ('MSG_Signal' = value)."""
    signals = {(m.name, s.name): 0.0 for m in MESSAGES for s in m.signals}
    for key, value in values.items():
        message, signal = key.split("_", 1)
        signals[message, signal] = value
    return signals


def test_every_truck_has_a_mapping_and_every_input_a_signal():
    for truck in available_trucks():
        load_can_mapping(truck)
    assert set(INPUT_SIGNALS) == set(INPUT_NAMES)
    assert sorted(n for names in MESSAGE_INPUTS.values() for n in names) == sorted(INPUT_NAMES)
    for pairs in INPUT_SIGNALS.values():
        for message, signal in pairs:
            MESSAGE_BY_NAME[message].signal(signal)


def test_conversions_by_hand(road):
    x = estimator_inputs(road, decoded(VDC2_SteerWheelAngle=2.0, VDC2_YawRate=0.1, HRW_FrontAxleLeftWheelSpeed=36.0,
                                       HRW_FrontAxleRightWheelSpeed=37.0, HRW_RearAxleLeftWheelSpeed=18.0,
                                       HRW_RearAxleRightWheelSpeed=18.0, EBC1_BrakePedalPosition=50.0,
                                       EEC1_ActualEnginePercentTorque=40.0, ASC4_BellowPressFrontAxleLeft=400.0,
                                       ASC4_BellowPressRearAxleRight=490.0, AXACC_FrontAxleRollAccel=-0.25))
    assert x["delta"] == pytest.approx(0.1)                   # 2 rad at the wheel / ratio 20
    assert x["yaw_rate"] == 0.1
    assert x["omega_f"] == pytest.approx(36.5 / 3.6 / 0.51)   # mean of both wheels, km/h -> m/s, / r_w_f
    assert x["omega_r"] == pytest.approx(5.0 / 0.51)
    assert x["T_f"] == pytest.approx(-0.5 * 2.0e4)            # half pedal x front brake torque
    assert x["T_r"] == pytest.approx(0.4 * 2100.0 * 3.4 - 0.5 * 3.14e4)  # engine x ratio - rear brake
    assert x["F_s_fl"] == pytest.approx(400e3 * 0.07)         # kPa -> Pa x effective area
    assert x["F_s_rr"] == pytest.approx(490e3 * 0.10)
    assert x["F_s_fr"] == 0.0
    assert x["a_phi_f"] == -0.25


def test_signal_values_invert_the_conversions(road):
    inputs = {"delta": 0.05, "yaw_rate": -0.2, "a_y": 1.5, "a_x": -0.7, "omega_f": 20.0, "omega_r": 19.0,
              "T_f": -4000.0, "T_r": 0.66625 * 7140.0 - 0.2 * 3.14e4, "F_s_fl": 3e4, "F_s_fr": 2.9e4, "F_s_rl": 5e4, "F_s_rr": 4.8e4,
              "a_z_f": 0.3, "a_z_r": -0.2, "a_phi_f": 0.1, "a_phi_r": -0.1}
    held = {}
    for message in MESSAGES:  # table order: EBC1 before EEC1, which uses the held pedal
        held.update({(message.name, s): v for s, v in signal_values(road, message.name, inputs, held).items()})
    assert held["EBC1", "BrakePedalPosition"] == pytest.approx(20.0)    # 4000 / 2e4
    # 66.625 % of the rear reference torque: 66 % in SPN 513, 0.625 % in SPN 4154
    assert held["EEC1", "ActualEnginePercentTorque"] == 66.0
    assert held["EEC1", "ActualEnginePercentTorqueHighResolution"] == pytest.approx(0.625)
    back = estimator_inputs(road, held)
    for name, value in inputs.items():
        assert back[name] == pytest.approx(value, rel=1e-12, abs=1e-12), name


def test_engine_torque_in_two_signals_by_hand(road):
    assert split_percent_torque(1.56) == {"ActualEnginePercentTorque": 1.0,
                                          "ActualEnginePercentTorqueHighResolution": 0.5}   # 1.56 -> 1.5 on 0.125 %
    assert split_percent_torque(-3.3) == {"ActualEnginePercentTorque": -4.0,
                                          "ActualEnginePercentTorqueHighResolution": 0.75}  # -3.25 = -4 + 0.75
    assert split_percent_torque(130.0) == {"ActualEnginePercentTorque": 125.0,
                                           "ActualEnginePercentTorqueHighResolution": 0.875}  # the top of both
    assert split_percent_torque(-200.0) == {"ActualEnginePercentTorque": -125.0,
                                            "ActualEnginePercentTorqueHighResolution": 0.0}
    base = decoded(EEC1_ActualEnginePercentTorque=40.0)
    for fraction, percent in ((0.375, 40.375), (0.875, 40.875), (1.875, 40.0), (1.0, 40.0)):
        # raw 8-15 of the 4-bit SPN 4154 is not a fraction (15: not available): only SPN 513 counts
        x = estimator_inputs(road, {**base, ("EEC1", "ActualEnginePercentTorqueHighResolution"): fraction})
        assert x["T_r"] == pytest.approx(percent / 100.0 * 7140.0), fraction
    without = {key: value for key, value in base.items() if key[1] != "ActualEnginePercentTorqueHighResolution"}
    assert estimator_inputs(road, without)["T_r"] == pytest.approx(0.4 * 7140.0)  # a DBC without SPN 4154


def test_resolutions_of_the_inputs(road):
    assert input_resolution(road, "T_r") == pytest.approx(0.00125 * 7140.0)  # SPN 4154's 0.125 %, not SPN 513's 1 %
    assert input_resolution(road, "T_f") == pytest.approx(0.004 * 2.0e4)
    assert input_resolution(road, "a_phi_f") == pytest.approx(0.005)
    axacc = MESSAGE_BY_NAME["AXACC"]
    # the axle accelerations of the road truck on the class C road (36 m/s2, 88 rad/s2) fit with margin
    assert axacc.signal("RearAxleHeaveAccel").quantise(36.4) == pytest.approx(36.4)
    assert axacc.signal("FrontAxleRollAccel").quantise(-87.8) == pytest.approx(-87.8)
    assert axacc.signal("FrontAxleRollAccel").raw_limits == (0, 64255)  # J1939's valid 2-byte raw values


def test_frames_carry_values_on_the_j1939_grid():
    angle = MESSAGE_BY_NAME["VDC2"].signal("SteerWheelAngle")
    assert angle.raw(0.1) == 32229                               # round((0.1 + 31.374) * 1024)
    assert angle.quantise(0.1) == 32229 / 1024 - 31.374          # the grid is offset by the SPN's offset
    assert angle.raw(100.0) == 64253                             # clamped to the range: floor(62.748 * 1024)
    pedal = MESSAGE_BY_NAME["EBC1"].signal("BrakePedalPosition")
    assert pedal.raw(-3.0) == 0 and pedal.raw(100.0) == 250 and pedal.quantise(50.1) == pytest.approx(50.0)
    torque = MESSAGE_BY_NAME["EEC1"].signal("ActualEnginePercentTorque")
    assert torque.raw_limits == (0, 250) and torque.quantise(-0.4) == 0.0


def test_identifiers_by_hand():
    assert frame_id(6, 61449, 0x0B) == 0x18F0090B                # VDC2 from the brakes
    assert frame_id(3, 61444, 0x00) == 0x0CF00400                # EEC1 from engine #1
    assert MESSAGE_BY_NAME["ASC4"].frame_id == 0x18FE582F
    assert pgn_of(0x18F0090B) == 61449 and pgn_of(0x0CFF1090) == 0xFF10
    assert pgn_of(0x18EAFF00) == 0xEA00                          # PDU1: the destination is not part of the PGN


def test_bad_mapping_files_are_named(tmp_path):
    with pytest.raises(ParameterError, match="no CAN mapping for the truck 'bus'"):
        load_can_mapping("bus")
    text = (load_can_mapping.__globals__["CAN_MAPPING_DIR"] / "road_truck_18t.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("value = 20.0", "value = -20.0"))
    with pytest.raises(ParameterError, match="'steering_ratio' must be"):
        load_can_mapping(bad)
    bad.write_text(text.replace("AXACC = 0x90", "AXACC = 300"))
    with pytest.raises(ParameterError, match="source address of AXACC must be an integer 0-253"):
        load_can_mapping(bad)
    bad.write_text(text + "\n[source_addresses.X]\n")
    with pytest.raises(ParameterError, match="not TOML|unknown messages"):
        load_can_mapping(bad)
    bad.write_text("steering_ratio = ")
    with pytest.raises(ParameterError, match="is not TOML"):
        load_can_mapping(bad)


@pytest.mark.parametrize("truck", available_trucks())
def test_twice_the_static_bellow_pressure_fits_in_asc4(truck):
    # a clipped pressure is a wrong spring force, hence a wrong wheel load (the mining truck's
    # struts at 0.03 m2 reached 7.4 MPa in a step steer, beyond ASC4's 6.4 MPa)
    from truck_contract.constants import GRAVITY
    from truck_plant.parameters import load_truck
    described = load_truck(truck)
    v, can = described.vehicle, described.can
    front_wheel, rear_wheel = v.static_wheel_loads()
    pressures_kpa = ((front_wheel - v.m_a_f * GRAVITY / 2) / can.bellow_area_front / 1e3,
                     (rear_wheel - v.m_a_r * GRAVITY / 2) / can.bellow_area_rear / 1e3)
    highest = MESSAGE_BY_NAME["ASC4"].signal("BellowPressFrontAxleLeft").maximum
    assert 2.0 * max(pressures_kpa) <= highest, pressures_kpa
