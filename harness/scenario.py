"""Manoeuvres: scenario files, the steering profile and the driver's speed control.

A scenario file (`scenarios/<name>.toml`) gives a one-line description, the duration, the
steering profile kind with its timing, the road class, an optional speed profile and, per
truck, the speed and the steering amplitude (road-wheel angle). The driver is open-loop in
steering (the profile) and closed-loop in speed: a PI controller on the CG speed with a
feed-forward of the rolling resistance, the drag and the reference acceleration, whose torque
goes to the rear (drive) axle or, when negative, to the brakes split by static axle load.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from truck_contract.constants import GRAVITY
from truck_plant.parameters import TruckDescription, available_trucks
from truck_plant.prescribed_forces import PaperScenario

SCENARIO_DIR = Path(__file__).with_name("scenarios")
PAPER_SCENARIO = "paper_constant_steer"


class ScenarioError(ValueError):
    """A scenario that does not exist, or has no settings for the truck asked for."""


def available_scenarios() -> list[str]:
    """The manoeuvres of scenarios/ (the paper's scenario, which `python -m harness paper` runs, apart)."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml") if p.stem != PAPER_SCENARIO)


@dataclass(frozen=True)
class Manoeuvre:
    """One scenario for one truck."""

    name: str
    description: str
    vehicle: str
    duration: float            # s
    settle_time: float         # s, errors are measured from here on
    speed: float               # m/s, initial and reference speed
    amplitude: float           # rad, road-wheel steering amplitude
    steering: dict = field(default_factory=dict)
    speed_profile: tuple = ()  # ((t s, speed change m/s), ...)
    road_class: int = 0

    def steering_angle(self, t: float) -> float:
        """Road-wheel angle [rad] at time t [s]."""
        s, A = self.steering, self.amplitude
        kind = s.get("kind", "none")
        if kind == "none":
            return 0.0
        tau = t - s["start"]
        if tau <= 0.0:
            return 0.0
        if kind in ("constant", "step"):
            return A * min(tau / s["ramp"], 1.0)
        if kind == "sine_with_dwell":
            period = 1.0 / s["frequency"]
            if tau < 0.75 * period:
                return A * math.sin(2 * math.pi * tau / period)
            if tau < 0.75 * period + s["dwell"]:
                return -A
            tau -= s["dwell"]
            return A * math.sin(2 * math.pi * tau / period) if tau < period else 0.0
        if kind == "double_lane_change":
            period = 1.0 / s["frequency"]
            if tau < period:
                return A * math.sin(2 * math.pi * tau / period)
            tau -= period + s["gap"]
            return -A * math.sin(2 * math.pi * tau / period) if 0.0 <= tau < period else 0.0
        raise ValueError(f"scenario {self.name}: unknown steering kind {kind!r}")

    def reference_speed(self, t: float) -> tuple[float, float]:
        """(reference speed [m/s], reference acceleration [m/s2]) at t."""
        if not self.speed_profile:
            return self.speed, 0.0
        times, changes = np.array(self.speed_profile, dtype=float).T
        change = float(np.interp(t, times, changes))
        k = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2))
        slope = (changes[k + 1] - changes[k]) / (times[k + 1] - times[k]) if times[0] <= t < times[-1] else 0.0
        return self.speed + change, slope


def paper_manoeuvre(duration: float | None = None) -> Manoeuvre:
    """The paper's set-up for the plant's prescribed_forces mode (docs/method.md section 7.1):
    its truck and duration (the plant generates the rest)."""
    paper = PaperScenario()
    return Manoeuvre(name=PAPER_SCENARIO, description="Paper's constant-steer curve, injected forces",
                     vehicle=paper.vehicle, duration=paper.duration if duration is None else duration,
                     settle_time=1.0, speed=paper.speed0, amplitude=0.0)


def load_manoeuvre(name: str, vehicle: str) -> Manoeuvre:
    """The scenario `name` of scenarios/ for the truck `vehicle`; ScenarioError names the choices."""
    path = SCENARIO_DIR / f"{name}.toml"
    if name not in available_scenarios():
        raise ScenarioError(f"unknown scenario '{name}'; choose from {', '.join(available_scenarios())}")
    with path.open("rb") as stream:
        data = tomllib.load(stream)
    if vehicle not in data.get("vehicles", {}):
        raise ScenarioError(f"scenario '{name}' has no settings for the truck '{vehicle}'; it has "
                            f"{', '.join(data.get('vehicles', {})) or 'none'} (trucks: {', '.join(available_trucks())})")
    per_vehicle = data["vehicles"][vehicle]
    return Manoeuvre(name=name, description=data["description"], vehicle=vehicle, duration=data["duration"],
                     settle_time=data.get("settle_time", 1.0), speed=per_vehicle["speed"],
                     amplitude=per_vehicle["amplitude"], steering=data.get("steering", {}),
                     speed_profile=tuple(map(tuple, data.get("speed_profile", ()))),
                     road_class=data.get("road_class", 0))


class SpeedDriver:
    """PI speed control with feed-forward; torques for the plant's command inputs."""

    def __init__(self, truck: TruckDescription, k_p: float = 0.8, k_i: float = 0.1) -> None:
        self.truck = truck
        self.k_p, self.k_i = k_p, k_i  # 1/s, 1/s2 (acceleration per speed error)
        self.integral = 0.0            # m/s.s

    def commands(self, manoeuvre: Manoeuvre, t: float, speed: float, h: float) -> dict[str, float]:
        v, p = self.truck.vehicle, self.truck.plant
        v_ref, a_ref = manoeuvre.reference_speed(t)
        error = v_ref - speed
        self.integral += error * h
        resistance = self.truck.tyre.rolling_resistance * v.m * GRAVITY + 0.5 * p.air_density * p.CdA * speed ** 2
        force = v.m * (a_ref + self.k_p * error + self.k_i * self.integral) + resistance  # N at the wheels
        torque = force * v.r_w_r
        front_share = v.front_axle_share
        if torque >= 0.0:
            return {"steering_cmd": manoeuvre.steering_angle(t), "T_drive_f": 0.0, "T_drive_r": torque,
                    "T_brake_f": 0.0, "T_brake_r": 0.0}
        return {"steering_cmd": manoeuvre.steering_angle(t), "T_drive_f": 0.0, "T_drive_r": 0.0,
                "T_brake_f": -torque * front_share, "T_brake_r": -torque * (1.0 - front_share)}
