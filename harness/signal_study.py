"""Which signal limits the estimate under the realistic sensors (core co-simulation, no FMU).

For the road truck's manoeuvres of the floors, runs the plant and estimator cores together
(same equations as the FMUs, faster) with the realistic sensor profile, then again with one
group of signals delivered exactly while the others stay realistic. The drop of the worst
RMS error (over the peak of the true force, at least 10 % of the static axle load, as in the
report) when a group is made exact shows how much that group limits it.

    python -m harness signals [--observer fmu_defaults]
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from truck_contact_forces import ContactForceEstimator, ObserverSettings
from truck_contract.codes import SensorProfile
from truck_contract.constants import GRAVITY
from truck_contract.signals import FORCE_NAMES, INPUT_NAMES
from truck_plant.dynamics import Commands, TruckPlantModel
from truck_plant.parameters import load_truck, with_payload
from truck_plant.road import RoadProfile
from truck_plant.sensors import SensorModel

from .metrics import error_table
from .configurations import load_observers
from .report import IN_PLANE, VERTICAL
from .scenario import SpeedDriver, load_manoeuvre

STUDY_SCENARIOS = ("steady_state_circular", "step_steer", "double_lane_change")
GROUPS = {
    "none (all realistic)": (),
    "yaw_rate": ("yaw_rate",),
    "a_y": ("a_y",),
    "a_x": ("a_x",),
    "delta": ("delta",),
    "wheel speeds": ("omega_f", "omega_r"),
    "torques": ("T_f", "T_r"),
    "spring forces": ("F_s_fl", "F_s_fr", "F_s_rl", "F_s_rr"),
    "axle accelerometers": ("a_z_f", "a_z_r", "a_phi_f", "a_phi_r"),
}


def run_core(scenario: str, vehicle: str, settings: ObserverSettings, exact: frozenset[str], step: float = 0.01,
             seed: int = 1, payload_share: float = 1.0) -> pd.DataFrame:
    """Plant core + sensors + estimator core; returns the error table of the run. `payload_share`
    [-]: the truck carries this share of its set's payload (1 laden, 0 empty), and the estimator
    has that truck's parameters."""
    manoeuvre = load_manoeuvre(scenario, vehicle)
    truck = with_payload(load_truck(vehicle), payload_share)
    plant = TruckPlantModel(truck, RoadProfile(manoeuvre.road_class, 1))
    plant.reset(manoeuvre.speed)
    sensors = SensorModel(truck, SensorProfile.REALISTIC, seed, exact)
    estimator = ContactForceEstimator(truck.vehicle, settings)
    driver = SpeedDriver(truck)
    rows, truths = [], []
    n = int(round(manoeuvre.duration / step))
    for k in range(n + 1):
        t = k * step
        speed = float(plant.measure(Commands())[2]["speed"])
        c = driver.commands(manoeuvre, t, speed, step)
        commands = Commands(c["steering_cmd"], c["T_drive_f"], c["T_drive_r"], c["T_brake_f"], c["T_brake_r"])
        measured, truth, _ = plant.measure(commands)
        inputs = sensors.measure(t, measured)
        rows.append(estimator.update(t, [inputs[name] for name in INPUT_NAMES]))
        truths.append([t] + [truth[f"{name}_true"] for name in FORCE_NAMES])
        if k < n:
            plant.step(step, commands)
    truth = pd.DataFrame(truths, columns=["time"] + [f"{name}_true" for name in FORCE_NAMES])
    estimate = pd.DataFrame(rows, columns=list(FORCE_NAMES))
    weight, front_share = truck.vehicle.m * GRAVITY, truck.vehicle.front_axle_share
    return error_table(estimate, truth, FORCE_NAMES, t_from=manoeuvre.settle_time,
                       static_axle_loads=(weight * front_share, weight * (1.0 - front_share)))


def run(observer: str = "fmu_defaults", vehicle: str = "road_truck_18t") -> pd.DataFrame:
    parameters = load_observers()[observer]["parameters"]
    settings = ObserverSettings.from_values(**parameters)
    rows = []
    for scenario in STUDY_SCENARIOS:
        for group, names in GROUPS.items():
            table = run_core(scenario, vehicle, settings, frozenset(names))
            rows.append({"scenario": scenario, "exact signals": group,
                         **{f"{f} [%]": 100 * table.loc[f, "rms_over_floor_peak"] for f in FORCE_NAMES},
                         "worst in-plane [%]": 100 * table.loc[list(IN_PLANE), "rms_over_floor_peak"].max(),
                         "worst vertical [%]": 100 * table.loc[list(VERTICAL), "rms_over_floor_peak"].max()})
            print(f"  {scenario:22s} exact: {group:22s} in-plane {rows[-1]['worst in-plane [%]']:6.2f} %  "
                  f"vertical {rows[-1]['worst vertical [%]']:5.2f} %", flush=True)
    return pd.DataFrame(rows)


def main(output_dir: Path, observer: str = "fmu_defaults") -> int:
    print(f"Signal study, road truck, observer {observer}, realistic sensors except the exact group:")
    table = run(observer)
    output_dir.mkdir(parents=True, exist_ok=True)
    table.to_csv(output_dir / "signal_study.csv", index=False)
    print(f"\nWritten: {output_dir / 'signal_study.csv'}")
    return 0
