"""Parameter sets load with units and sources; impossible values are refused by name."""

from __future__ import annotations

import dataclasses
import math

import pytest

from truck_contact_forces.interface import estimator_variables
from truck_contact_forces.settings import ObserverSettings, available_presets, observer_preset
from truck_contract.constants import GRAVITY
from truck_contract.parameter_fields import ParameterError
from truck_contract.vehicle import VEHICLE_SET_DIR, VehicleParameters, available_vehicles, load_vehicle_parameters
from truck_plant.settings import PlantSettings


def test_bundled_sets():
    assert set(available_vehicles()) >= {"road_truck_18t", "mining_truck_76t"}


def test_road_truck_is_18_t_within_eu_axle_limits(road_truck):
    front, rear = road_truck.static_wheel_loads()
    assert road_truck.m == 18000.0
    assert 2 * rear / GRAVITY <= 11500.0          # EU 96/53/EC driving-axle limit [kg]
    assert 2 * (front + rear) == pytest.approx(road_truck.m * GRAVITY)


def test_mining_truck_wheel_loads_are_in_the_papers_range(mining_truck):
    for load in mining_truck.static_wheel_loads():
        assert 1.4e5 <= load <= 2.5e5


def test_roll_centre_defaults_to_axle_height(mining_truck, road_truck):
    # the mining truck's set gives no roll centre: the paper's assumption 1 (h_rc = h_a)
    assert mining_truck.h_rc_f == mining_truck.h_a_f and mining_truck.h_rc_r == mining_truck.h_a_r
    assert (road_truck.h_rc_f, road_truck.h_rc_r) == (0.55, 0.80)


def test_every_entry_has_unit_and_source():
    import tomllib
    for path in VEHICLE_SET_DIR.glob("*.toml"):
        data = tomllib.loads(path.read_text())
        for name, entry in data.items():
            if name != "meta":
                assert entry["unit"] == VehicleParameters.__dataclass_fields__[name].metadata["unit"]
                assert entry["source"]


def test_negative_mass_is_refused_by_name(road_truck):
    with pytest.raises(ParameterError, match=r"parameter 'm' = -1 kg is out of range: total mass must be >= 500 kg and <= 1e\+06 kg"):
        dataclasses.replace(road_truck, m=-1.0)


@pytest.mark.parametrize("change, message", [
    (dict(r_w_f=1e-300), r"'r_w_f' = 1e-300 m is out of range: effective rolling radius, front must be >= 0.1 m"),
    (dict(h_rc_r=math.nan), r"'h_rc_r' = nan m is not a finite number"),
    (dict(I_w_r=1e9), r"'I_w_r' = 1e\+09 kg.m2 is out of range"),
])
def test_vehicle_parameters_are_bounded_on_both_sides(road_truck, change, message):
    with pytest.raises(ParameterError, match=message):
        dataclasses.replace(road_truck, **change)


def test_axles_heavier_than_the_truck_are_refused_naming_both(road_truck):
    with pytest.raises(ParameterError, match=r"parameters 'm_a_f' \+ 'm_a_r' = 11000 kg must be less than 'm' = 10000 kg: "
                                             r"the axles' \(unsprung\) masses are part of the total mass"):
        dataclasses.replace(road_truck, m=10000.0, m_a_f=5000.0, m_a_r=6000.0)


def test_zero_wheelbase_is_refused(road_truck):
    with pytest.raises(ParameterError, match=r"parameter 'l_f' = 0 m is out of range"):
        dataclasses.replace(road_truck, l_f=0.0)


def test_all_bad_parameters_are_listed(road_truck):
    with pytest.raises(ParameterError, match=r"'I_z' = nan kg.m2 is not a finite number: yaw inertia about the CG must be >= 100 kg.m2 and <= 1e\+08 "
                       r"kg.m2; parameter 'r_w_f' = -0.5 m is out of range"):
        dataclasses.replace(road_truck, I_z=math.nan, r_w_f=-0.5)


@pytest.mark.parametrize("change, message", [
    (dict(alpha_wf=-1.0), r"'alpha_wf' = -1 rad/s3 is out of range"),
    (dict(alpha_wf=1e-4), r"'alpha_wf' = 0.0001 rad/s3 is out of range.*must be 0 \(1.1 L_wf, Levant's rule\) or >= 0.001"),
    (dict(lambda_r=-40.0), r"'lambda_r' = -40 is out of range"),
    (dict(K_wr=math.inf), r"'K_wr' = inf rad/s2 is not a finite number"),
    (dict(tau_eq=-0.1), r"'tau_eq' = -0.1 s is out of range"),
    (dict(observer=7), r"'observer' = 7 is out of range: observer type must be 1 first-order sliding mode, 2 "),
    (dict(lateral_mode=0), r"'lateral_mode' = 0 is out of range: lateral reconstruction must be 1 paper, 2 lateral"),
    (dict(n_substeps=0), r"'n_substeps' = 0 is out of range: .* must be an integer from 1 to 1000"),
    (dict(n_substeps=2147483647), r"'n_substeps' = 2147483647 is out of range"),
    (dict(lambda_wr=1e300), r"'lambda_wr' = 1e\+300 is out of range"),
    (dict(K_r=5e-324), r"'K_r' = 4.94066e-324 rad/s2 is out of range: .* must be >= 0.001 rad/s2"),
    (dict(delta_min=0.0), r"'delta_min' = 0 rad is out of range"),
    (dict(delta_max=1.6), r"'delta_max' = 1.6 rad is out of range"),
])
def test_impossible_observer_settings_are_refused(change, message):
    with pytest.raises(ParameterError, match=message):
        ObserverSettings.from_values(**change)


def test_the_settings_come_from_the_flat_fmu_names_and_give_them_back():
    parameters = {v.name for v in estimator_variables() if v.causality == "parameter"}
    assert set(ObserverSettings().values()) == parameters - {f.name for f in dataclasses.fields(VehicleParameters)}
    changed = ObserverSettings.from_values(observer=2, K_r=3.0, noise_T=50.0, v_standstill=0.5)
    assert (changed.observer, changed.gains.K_r, changed.wheels.noise_T, changed.limits.v_standstill) == (2, 3.0, 50.0, 0.5)
    assert ObserverSettings.from_values(**changed.values()) == changed
    with pytest.raises(ParameterError, match=r"^unknown observer settings: K_x \(no FMU parameter"):
        ObserverSettings.from_values(K_x=1.0)
    with pytest.raises(ParameterError, match=r"^parameter 'observer' = 9 .*; parameter 'K_r' = -1 rad/s2 .*; "
                                             r"parameter 'noise_T' = 0 N.m is out of range"):
        ObserverSettings.from_values(noise_T=0.0, K_r=-1.0, observer=9)  # every group's errors in one message


def test_wrong_unit_in_a_file_is_refused(tmp_path):
    source = (VEHICLE_SET_DIR / "road_truck_18t.toml").read_text()
    bad = tmp_path / "tonnes.toml"
    bad.write_text(source.replace('value = 18000.0, unit = "kg"', 'value = 18.0, unit = "t"'))
    with pytest.raises(ParameterError, match=r"'m' is given in 't', expected 'kg'"):
        load_vehicle_parameters(bad)


def test_missing_parameter_and_missing_file(tmp_path):
    source = (VEHICLE_SET_DIR / "road_truck_18t.toml").read_text()
    short = tmp_path / "short.toml"
    short.write_text("\n".join(line for line in source.splitlines() if not line.startswith("I_z")))
    with pytest.raises(ParameterError, match="missing parameters I_z"):
        load_vehicle_parameters(short)
    with pytest.raises(ParameterError, match="parameter set 'no_such_truck' not found"):
        load_vehicle_parameters("no_such_truck")


def test_presets_are_valid_settings_and_the_paper_preset_has_the_papers_gains():
    assert {"paper"} <= set(available_presets())
    for name in available_presets():
        ObserverSettings.from_values(**observer_preset(name)["parameters"])
    paper = observer_preset("paper")["parameters"]
    assert [paper[f"alpha_{c}"] for c in ("r", "wf", "wr")] == [600.0] * 3
    assert [paper[f"lambda_{c}"] for c in ("r", "wf", "wr")] == [40.0] * 3
    with pytest.raises(ParameterError, match="observer preset 'bogus' not found; presets: paper"):
        observer_preset("bogus")


@pytest.mark.parametrize("change, message", [
    (dict(vehicle="no_truck"), r"'vehicle' = 'no_truck' is out of range: .* must be one of mining_truck_76t, road_truck_18t"),
    (dict(mode=3), r"'mode' = 3 is out of range: plant mode must be 1 dynamics"),
    (dict(sensor_seed=-1), r"'sensor_seed' = -1 is out of range: seed of the sensor noise must be an integer from 0"),
    (dict(road_class=9), r"'road_class' = 9 is out of range: road \(ISO 8608 class\) must be 0 flat, 1 A"),
    (dict(max_substep=0.01), r"'max_substep' = 0.01 s is out of range: largest internal RK4 sub-step must be >= 1e-05 s and <= 0.005 s"),
])
def test_impossible_plant_settings_are_refused_by_name(change, message):
    with pytest.raises(ParameterError, match=message):
        PlantSettings(**change)
