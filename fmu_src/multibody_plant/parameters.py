"""The multibody plant's data: the own plant's truck (vehicle set, plant set, payload) plus the data
only a multibody model needs (`data/<vehicle>.toml`) and its TMeasy tyre (`data/tmeasy_*.toml`).

`MultibodyTruck` derives, once, what the MJCF model and the plant use: the static geometry (tyre
deflections, wheel-centre and sprung-CG heights), the springs' rates and preloads at the current
payload, and the bodies' masses and inertias (docs/method.md section 6.2.1). `data_sheet` states the
estimator's vehicle parameters of this truck that differ from the own plant's (the vehicle set).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from truck_contract.constants import GRAVITY
from truck_contract.parameter_fields import ParameterError
from truck_contract.vehicle import VehicleParameters
from truck_plant.parameters import (TruckDescription, available_trucks as plant_trucks, load_truck, roll_axis_height,
                                    roll_frequency, spring_frequency, with_payload)
from truck_plant.settings import PlantSettings

from .tmeasy import TMeasyTyre

DATA_DIR = Path(__file__).with_name("data")


@dataclass(frozen=True)
class MultibodyData:
    """Multibody-only data of one truck (SI units; sources in the data file)."""

    tyre: str                         # the TMeasy tyre data file (both axles)
    twin_spacing: float               # m, centre to centre of a twin pair (rear)
    wheel_mass_front: float           # kg, per wheel, part of the vehicle set's m_a_f
    wheel_mass_rear: float            # kg, per side (twin pair), part of m_a_r
    roll_centre_height_front: float   # m above ground
    roll_centre_height_rear: float    # m
    spring_frequency_front: float     # Hz, one spring on its static load (levelled: any payload)
    spring_frequency_rear: float      # Hz
    spring_length: float              # m, between the spring's seats at ride height
    anti_roll_stiffness_front: float  # N.m/rad, axle roll relative to the body
    anti_roll_stiffness_rear: float   # N.m/rad
    damper_rate_front: float          # N.s/m, per side
    damper_rate_rear: float           # N.s/m
    body_height: float                # m, vertical extent of the sprung body
    aero_height: float                # m, drag's centre of pressure above ground
    damper_half_track_front: float | None = None  # m; None: at the spring track
    damper_half_track_rear: float | None = None

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if name == "tyre" or value is None:
                continue
            if not value >= 0.0 or (value == 0.0 and not name.startswith("anti_roll")):
                raise ParameterError(f"multibody parameter '{name}' = {value!r} must be > 0")


def available_trucks() -> list[str]:
    """The trucks both plants have data for."""
    return [name for name in plant_trucks() if (DATA_DIR / f"{name}.toml").is_file()]


def load_multibody_data(name: str) -> MultibodyData:
    if name not in available_trucks():
        raise ParameterError(f"truck '{name}' has no multibody data; available: {', '.join(available_trucks())}")
    with (DATA_DIR / f"{name}.toml").open("rb") as stream:
        data = tomllib.load(stream)
    try:
        return MultibodyData(**{k: v["value"] for k, v in data.items() if k != "meta"})
    except TypeError as exc:
        raise ParameterError(f"multibody data '{name}': {exc}") from None


@dataclass(frozen=True)
class Axle:
    """One axle's derived data (SI units)."""

    x: float              # m, axle position ahead of the vehicle CG
    half_track: float     # m, l_t (rear: to the centre of the twin pair)
    spring_half_track: float  # m, l_s
    damper_half_track: float  # m
    tyres: int            # per side
    tyre_offsets: tuple[float, ...]  # m, each tyre's offset along the spin axis from the wheel centre
    wheel_centre_height: float  # m, at static equilibrium
    roll_centre_height: float   # m
    beam_mass: float      # kg, the axle without its wheels
    beam_roll_inertia: float  # kg.m2, about its CG: a rod of the track's length
    wheel_mass: float     # kg, per side
    wheel_spin_inertia: float  # kg.m2, per side (the vehicle set's I_w / 2)
    wheel_load: float     # N, static, per side
    spring_rate: float    # N/m, per side
    spring_preload: float  # N, per side, static
    damper_rate: float    # N.s/m, per side
    anti_roll_stiffness: float  # N.m/rad

    @property
    def yaw_inertia(self) -> float:
        """kg.m2, beam and wheels about the axle centre, vertical axis."""
        return self.beam_roll_inertia + 2.0 * (self.wheel_mass * self.half_track ** 2 + self.wheel_tilt_inertia)

    @property
    def wheel_tilt_inertia(self) -> float:
        """kg.m2, one side's wheel(s) about a diameter through the wheel centre."""
        spread = sum(o * o for o in self.tyre_offsets) / len(self.tyre_offsets)
        return 0.55 * self.wheel_spin_inertia + self.wheel_mass * spread


class MultibodyTruck:
    """The own plant's truck at a payload, with its multibody data and tyre."""

    def __init__(self, name: str, payload_share: float = 1.0, payload_shift: float = 0.0) -> None:
        self.name = name
        self.data = load_multibody_data(name)
        self.truck: TruckDescription = with_payload(load_truck(name), payload_share, payload_shift)
        self.tyre = TMeasyTyre.load(self.data.tyre)
        v, d, t = self.truck.vehicle, self.data, self.tyre
        front_load, rear_load = v.static_wheel_loads()  # N per side
        twin = d.twin_spacing / 2.0
        self.front = self._axle(v.l_f, v.l_t_f, v.l_s_f, d.damper_half_track_front, 1, (0.0,), front_load,
                                d.roll_centre_height_front, v.m_a_f, d.wheel_mass_front, v.I_w_f / 2.0,
                                d.spring_frequency_front, d.damper_rate_front, d.anti_roll_stiffness_front)
        self.rear = self._axle(-v.l_r, v.l_t_r, v.l_s_r, d.damper_half_track_rear, 2, (twin, -twin), rear_load,
                               d.roll_centre_height_rear, v.m_a_r, d.wheel_mass_rear, v.I_w_r / 2.0,
                               d.spring_frequency_rear, d.damper_rate_rear, d.anti_roll_stiffness_rear)
        if t.unloaded_radius <= max(a.wheel_load / (a.tyres * t.vertical_stiffness) for a in self.axles):
            raise ParameterError(f"truck '{name}': the tyres' static deflection exceeds their radius")

    def _axle(self, x, l_t, l_s, l_d, tyres, offsets, load, h_rc, m_a, m_w, I_spin, frequency, c_d, k_arb) -> Axle:
        t = self.tyre
        beam = m_a - 2.0 * m_w
        if not beam > 0.0:
            raise ParameterError(f"truck '{self.name}': two wheels of {m_w:g} kg outweigh the axle's {m_a:g} kg")
        preload = load - m_a * GRAVITY / 2.0
        return Axle(x=x, half_track=l_t, spring_half_track=l_s, damper_half_track=l_d if l_d is not None else l_s,
                    tyres=tyres, tyre_offsets=offsets,
                    wheel_centre_height=t.unloaded_radius - load / (tyres * t.vertical_stiffness),
                    roll_centre_height=h_rc, beam_mass=beam, beam_roll_inertia=beam * (2.0 * l_t) ** 2 / 12.0,
                    wheel_mass=m_w, wheel_spin_inertia=I_spin, wheel_load=load,
                    spring_rate=(2.0 * math.pi * frequency) ** 2 * preload / GRAVITY, spring_preload=preload,
                    damper_rate=c_d, anti_roll_stiffness=k_arb)

    @property
    def axles(self) -> tuple[Axle, Axle]:
        return self.front, self.rear

    @cached_property
    def sprung_mass(self) -> float:
        """kg, the vehicle set's mass without the axles (wheels included in them)."""
        v = self.truck.vehicle
        return v.m - v.m_a_f - v.m_a_r

    @cached_property
    def sprung_cg(self) -> tuple[float, float]:
        """(x ahead of the vehicle CG, height above ground) of the sprung body's CG [m]."""
        v, h_cg = self.truck.vehicle, self.truck.plant.h_cg
        unsprung = [(v.m_a_f, self.front), (v.m_a_r, self.rear)]
        x = -sum(m * a.x for m, a in unsprung) / self.sprung_mass
        z = (v.m * h_cg - sum(m * a.wheel_centre_height for m, a in unsprung)) / self.sprung_mass
        return x, z

    @cached_property
    def sprung_inertia(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) inertia of the sprung body about its CG [kg.m2].

        Roll: the plant set's I_xx_s. Yaw: what is left of the vehicle set's I_z after the axles
        (beam and wheels about their centres, and their masses at their positions). Pitch: the vehicle
        set's I_y_s, raised where needed to I_zz - I_xx + m_s h^2 / 6, the least that a rigid body of
        vertical extent h (`body_height`) can have (a box's I_xx + I_yy - I_zz = m h^2 / 6)."""
        v, m_s = self.truck.vehicle, self.sprung_mass
        x_s = self.sprung_cg[0]
        I_zz = v.I_z - m_s * x_s ** 2 - sum(m * a.x ** 2 + a.yaw_inertia for m, a in
                                            ((v.m_a_f, self.front), (v.m_a_r, self.rear)))
        I_xx = self.truck.plant.I_xx_s
        if not I_zz > 0.0:
            raise ParameterError(f"truck '{self.name}': its axles take more than the yaw inertia I_z = {v.I_z:g} kg.m2")
        I_yy = max(v.I_y_s, I_zz - I_xx + m_s * self.data.body_height ** 2 / 6.0)
        return I_xx, I_yy, I_zz

    @cached_property
    def roll_lever(self) -> float:
        """Height [m] of the sprung body's CG above the roll axis through the design roll centres (the roll
        hinges at ride height), at the CG's longitudinal position."""
        x_s, z_s = self.sprung_cg
        return z_s - roll_axis_height(self.front.roll_centre_height, self.rear.roll_centre_height,
                                      self.front.x, -self.rear.x, x_s)


def data_sheet(vehicle: str, payload_share: float) -> dict[str, float]:
    """The estimator's vehicle parameters (`VehicleParameters` names, SI units) whose values for this plant's
    truck `vehicle` carrying `payload_share` of its set's payload differ from the own plant's truck at that
    payload (`with_payload(load_truck(vehicle), payload_share).vehicle`: the vehicle set), computed from this
    plant's data as a data sheet would state them, each by the estimator's definition of the parameter
    (docs/method.md sections 3.2, 5.5-5.7; 6.2.1). Not the roll-centre heights h_rc_f, h_rc_r."""
    PlantSettings(vehicle=vehicle, payload_share=payload_share)  # ParameterError for a truck or share not admitted
    truck = MultibodyTruck(vehicle, payload_share)
    v = truck.truck.vehicle
    sheet = {}
    for tag, axle in (("f", truck.front), ("r", truck.rear)):
        spring_roll_stiffness = 2.0 * axle.spring_rate * axle.spring_half_track ** 2  # N.m/rad, 2 k_s l_s^2
        # the springs' natural frequency on their static load, sqrt(k_s g / F_s) / (2 pi) (method 5.7)
        sheet[f"spring_frequency_{tag}"] = spring_frequency(axle.spring_rate, axle.spring_preload)
        # c_s / k_s of dampers at the spring line (method 3.2: F_d = tau_d d(F_s_l - F_s_r)/dt) of the same roll
        # moment as the plant's at their own track l_d: c_s = c_d (l_d / l_s)^2
        sheet[f"damper_time_constant_{tag}"] = (axle.damper_rate * (axle.damper_half_track / axle.spring_half_track) ** 2
                                               / axle.spring_rate)
        # the roll hinge's stiffness over the springs' roll stiffness, k_arb / (2 k_s l_s^2) (method 3.2)
        sheet[f"roll_stiffness_ratio_{tag}"] = axle.anti_roll_stiffness / spring_roll_stiffness
        # the springs' seats from the axle's centre, laterally
        sheet[f"l_s_{tag}"] = axle.spring_half_track
    # the rear twin pairs' spacing, centre to centre
    sheet["twin_spacing_r"] = truck.data.twin_spacing
    # the TMeasy tyre's longitudinal slip stiffness over its load, dF0_x / F_z at the static load (method 4.7)
    for tag, axle in (("f", truck.front), ("r", truck.rear)):
        load = axle.wheel_load / axle.tyres  # N, one tyre's
        slope = truck.tyre.slip_stiffness(load)  # N
        sheet[f"tyre_slip_stiffness_{tag}"] = slope / load
        # and its relaxation length there, dF0_x / c_x (method 4.7, 6.2.1)
        sheet[f"tyre_relaxation_length_{tag}"] = slope / truck.tyre.longitudinal_stiffness
    # the TMeasy tyre's rolling-resistance coefficient (the plant's moment f_rr F_z r on the wheel)
    sheet["f_rr"] = truck.tyre.rolling_resistance
    # the sprung body's pitch inertia about its CG, as the MJCF has it
    sheet["I_y_s"] = truck.sprung_inertia[1]
    # the sprung CG above the roll axis through the design roll centres
    sheet["roll_lever"] = truck.roll_lever
    # (m_s h_s laden - m_s h_s empty) / payload (method 5.5), of this plant's roll levers
    laden, empty = MultibodyTruck(vehicle, 1.0), MultibodyTruck(vehicle, 0.0)
    sheet["payload_roll_lever"] = ((laden.sprung_mass * laden.roll_lever - empty.sprung_mass * empty.roll_lever)
                                   / (laden.sprung_mass - empty.sprung_mass))
    # the body's roll on springs and hinges, axles held still (method 5.5, 9.2): K = sum 2 k_s l_s^2 + k_arb
    stiffness = sum(2.0 * a.spring_rate * a.spring_half_track ** 2 + a.anti_roll_stiffness for a in truck.axles)
    sheet["body_roll_frequency"] = roll_frequency(stiffness, truck.sprung_mass, truck.roll_lever,
                                                  truck.sprung_inertia[0], v.m)
    assert set(sheet) <= {f.name for f in dataclasses.fields(VehicleParameters)}, set(sheet)
    return {name: value for name, value in sheet.items() if value != getattr(v, name)}
