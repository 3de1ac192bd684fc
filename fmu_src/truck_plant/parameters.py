"""Parameters of the reference truck plant: the shared vehicle set plus plant-only data.

A plant set is `data/<vehicle>.toml` (suspension, inertias of the sprung body, tyres per wheel,
aerodynamics), each field with unit and source; the vehicle parameters that the estimator also
uses (masses, geometry, wheel inertias and radii, roll centres) come from the contract's vehicle
set of the same name (`truck_contract/vehicles/`), and the sensor scales (steering ratio,
reference torques, bellow areas) from the truck's CAN mapping (`data/can/<vehicle>.toml`, read
by `can_mapping.py`, which a replay of a recorded log uses too), so that each fact is written
once (docs/method.md section 9).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from truck_contract.constants import GRAVITY
from truck_contract.parameter_fields import ParameterError
from truck_contract.vehicle import VehicleParameters, load_vehicle_parameters
from truck_contract.vehicle_model import payload_changed_body, payload_changed_pitch_inertia

from .can_mapping import CanMapping, load_can_mapping
from .tyre import MagicFormulaTyre

DATA_DIR = Path(__file__).with_name("data")
PAYLOAD_SHARE_MAX = 1.5  # -, the largest payload a truck carries, as a share of its set's


@dataclass(frozen=True)
class PlantParameters:
    """Plant-only parameters (SI units; see the data files for sources)."""

    h_cg: float          # m, CG height of the whole vehicle above ground
    I_xx_s: float        # kg.m2, sprung-mass roll inertia about its CG
    k_s_f: float         # N/m, suspension spring stiffness per side, front
    k_s_r: float         # N/m, rear
    tyres_front: int     # tyres per wheel position, front
    tyres_rear: int      # tyres per wheel position, rear (2: twin tyres)
    tyre_load_scale: float    # scale of the tyre set's nominal load (MF LFZO)
    tyre_radius_scale: float  # scale of the tyre set's radius and relaxation lengths
    CdA: float           # m2, drag coefficient x frontal area
    air_density: float   # kg/m3
    payload: float       # kg, the payload the set carries (part of the vehicle set's m, I_z, l_f)
    payload_x: float     # m, its CG behind the front axle
    payload_height: float  # m, its CG above ground

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not value > 0.0:
                raise ParameterError(f"plant parameter '{f.name}' = {value!r} must be > 0")
        # the dynamics model single front tyres and single or twin rear tyres (TYRE_POSITION)
        if self.tyres_front != 1 or self.tyres_rear not in (1, 2):
            raise ParameterError(f"plant parameters 'tyres_front' = {self.tyres_front!r}, 'tyres_rear' = "
                                 f"{self.tyres_rear!r}: the plant has 1 front tyre and 1 or 2 rear tyres per side")


@dataclass(frozen=True)
class TruckDescription:
    """Everything the plant needs: estimator-side vehicle parameters, plant data, tyre."""

    name: str
    vehicle: VehicleParameters
    plant: PlantParameters
    tyre: MagicFormulaTyre
    can: CanMapping   # what its CAN signals mean: the realistic sensors' scales

    def __post_init__(self) -> None:
        if not self.vehicle.I_y_s > 0.0:
            raise ParameterError(f"truck '{self.name}': the plant needs the vehicle set's 'I_y_s' > 0 (the sprung "
                                 f"body's pitch inertia), not {self.vehicle.I_y_s!r}")

    @property
    def sprung_mass(self) -> float:
        """kg."""
        return self.vehicle.m - self.vehicle.m_a_f - self.vehicle.m_a_r

    @property
    def anti_roll_stiffness(self) -> tuple[float, float]:
        """Anti-roll bar roll stiffness front, rear [N.m/rad], from the vehicle set's ratio to the
        springs' roll stiffness 2 k_s l_s^2 (the one place that fact is written)."""
        v, p = self.vehicle, self.plant
        return (v.roll_stiffness_ratio_f * 2.0 * p.k_s_f * v.l_s_f ** 2,
                v.roll_stiffness_ratio_r * 2.0 * p.k_s_r * v.l_s_r ** 2)

    @property
    def roll_lever(self) -> float:
        """Height of the sprung mass's CG above the roll axis through the roll centres, h_s [m]
        (method 9.2; the one place that fact is written)."""
        v, p = self.vehicle, self.plant
        h_s_cg = (v.m * p.h_cg - v.m_a_f * v.h_a_f - v.m_a_r * v.h_a_r) / self.sprung_mass
        return h_s_cg - roll_axis_height(v.h_rc_f, v.h_rc_r, v.l_f, v.l_r)

    @property
    def roll_inertia(self) -> float:
        """Roll inertia of the sprung mass about the roll axis, I_xs = I_xx_s + m_s h_s^2 [kg.m2] (method 9.2)."""
        return self.plant.I_xx_s + self.sprung_mass * self.roll_lever ** 2

    @property
    def body_roll_frequency(self) -> float:
        """Natural frequency [Hz] of the sprung body's roll on the springs and anti-roll bars (method 9.2):
        sqrt((K - m_s g h_s) / (I_xx_s + m_s h_s^2 - (m_s h_s)^2 / m)) / (2 pi), K = sum 2 k_s l_s^2 + k_arb
        [N.m/rad] (axles held still, dampers off). The vehicle set's `body_roll_frequency` is this
        (tests/test_plant.py)."""
        v, p = self.vehicle, self.plant
        stiffness = 2.0 * p.k_s_f * v.l_s_f ** 2 + 2.0 * p.k_s_r * v.l_s_r ** 2 + sum(self.anti_roll_stiffness)
        return roll_frequency(stiffness, self.sprung_mass, self.roll_lever, p.I_xx_s, v.m)

    @property
    def spring_frequencies(self) -> tuple[float, float]:
        """Natural frequency [Hz] of the front and rear springs under their static load, sqrt(k_s g / F_s) /
        (2 pi) with F_s the static load of one spring (method 9.3). The vehicle set's `spring_frequency_f` and
        `_r` are these (tests/test_plant.py); `with_payload` keeps them."""
        v, p = self.vehicle, self.plant
        front, rear = v.static_wheel_loads()
        loads = (front - v.m_a_f * GRAVITY / 2.0, rear - v.m_a_r * GRAVITY / 2.0)  # N, per spring
        return tuple(spring_frequency(k, load) for k, load in zip((p.k_s_f, p.k_s_r), loads))

    @property
    def tyre_loads(self) -> tuple[float, float]:
        """Static load of one tyre front, rear [N]: the wheel's over its tyres."""
        front, rear = self.vehicle.static_wheel_loads()
        return front / self.plant.tyres_front, rear / self.plant.tyres_rear

    @property
    def tyre_slip_stiffness(self) -> tuple[float, float]:
        """The tyres' longitudinal slip stiffness over their load K_x / F_z front, rear [-] at the static load
        (method 4.7). The vehicle set's `tyre_slip_stiffness_*` are these (tests/test_plant.py)."""
        return tuple(float(self.tyre.longitudinal_slip_stiffness(load) / load) for load in self.tyre_loads)

    @property
    def tyre_relaxation_length(self) -> tuple[float, float]:
        """The tyres' longitudinal relaxation length front, rear [m] at the static load (method 4.7). The vehicle
        set's `tyre_relaxation_length_*` are these (tests/test_plant.py)."""
        return tuple(float(self.tyre.longitudinal_relaxation_length(load)) for load in self.tyre_loads)

    @property
    def damping(self) -> tuple[float, float]:
        """Damping rate per side at the spring line front, rear [N.s/m], from the vehicle set's
        damper time constant c_s / k_s (the one place that fact is written)."""
        v, p = self.vehicle, self.plant
        return (v.damper_time_constant_f * p.k_s_f, v.damper_time_constant_r * p.k_s_r)


def spring_frequency(rate: float, load: float) -> float:
    """Natural frequency [Hz] of a spring of `rate` [N/m] under its static `load` [N], the mass load / g on it:
    sqrt(k_s g / F_s) / (2 pi) (method 9.3; the estimator's `spring_frequency_*`, 5.7)."""
    return math.sqrt(rate * GRAVITY / load) / (2.0 * math.pi)


def roll_axis_height(h_rc_f: float, h_rc_r: float, l_f: float, l_r: float, x: float = 0.0) -> float:
    """Height [m] of the roll axis through the front and rear roll centres (h_rc_f, h_rc_r [m] above ground, the
    axles l_f ahead of and l_r behind the CG [m]) at `x` [m] ahead of the CG (method 9.2)."""
    return (h_rc_f * (l_r + x) + h_rc_r * (l_f - x)) / (l_f + l_r)


def roll_frequency(stiffness: float, sprung_mass: float, lever: float, roll_inertia: float, mass: float) -> float:
    """Natural frequency [Hz] of a sprung body's roll, the axles held still, dampers off (method 9.2; the estimator's
    `body_roll_frequency`, 5.5): sqrt((K - m_s g h_s) / (I_xx_s + m_s h_s^2 - (m_s h_s)^2 / m)) / (2 pi), with the roll
    stiffness K [N.m/rad] of springs and bars, the sprung mass m_s [kg] at h_s = `lever` [m] above the roll axis, its
    roll inertia I_xx_s [kg.m2] about its CG and the whole mass m [kg] (the lateral coupling)."""
    inertia = roll_inertia + sprung_mass * lever ** 2 - (sprung_mass * lever) ** 2 / mass  # kg.m2
    return math.sqrt(max(stiffness - sprung_mass * GRAVITY * lever, 0.0) / inertia) / (2.0 * math.pi)


def data_sheet(vehicle: str, payload_share: float) -> dict[str, float]:
    """The estimator's vehicle parameters [SI units, by name] that this plant's truck `vehicle`, carrying
    `payload_share` of its set's payload, has otherwise than `with_payload(load_truck(vehicle),
    payload_share).vehicle` gives them: none. The vehicle sets state this plant's values (their sources) within
    their rounding, and `with_payload` moves them with the payload as the plant's own change: body_roll_frequency,
    spring_frequency_*, roll_lever, tyre_slip_stiffness_*, tyre_relaxation_length_* under 1 % off the plant's,
    laden and empty (tests/test_plant.py, tests/test_multibody_plant.py). The
    multibody plant's `data_sheet` is the one with values (method section 6.2.1)."""
    load_truck(vehicle)  # ParameterError naming the trucks there are
    if not 0.0 <= payload_share <= PAYLOAD_SHARE_MAX:
        raise ParameterError(f"payload_share = {payload_share!r} must be in [0, {PAYLOAD_SHARE_MAX:g}]")
    return {}


def with_payload(truck: TruckDescription, share: float = 1.0, shift: float = 0.0) -> TruckDescription:
    """The truck carrying `share` times its set's payload [-], moved `shift` [m] backwards.

    docs/method.md section 9.1: the set's payload is taken off and the new one put on with
    `payload_changed_body` (mass, CG, yaw inertia; the payload's yaw radius of gyration is the
    vehicle set's `payload_gyration_radius`); the CG height follows, the pitch inertia changes as
    the yaw inertia does, the roll inertia with the sprung mass; the air springs, levelled to the
    new load, keep their bounce frequency (stiffness in proportion to the static spring load,
    damping to its square root); the steel anti-roll bars keep their stiffness, so their ratio to the
    springs' roll stiffness goes with the inverse of the spring load (the set's `roll_stiffness_ratio_*`
    holds at the set's load); the tyres' slip stiffness and relaxation length are the tyre's at the new
    static loads. share 1 and shift 0 is the set itself.
    """
    if share == 1.0 and shift == 0.0:
        return truck
    v, p = truck.vehicle, truck.plant
    k = v.payload_gyration_radius
    m_empty, l_f_empty, I_z_empty = payload_changed_body(v.m, v.l_f, v.I_z, -p.payload, p.payload_x, k)
    payload = share * p.payload
    m, l_f, I_z = payload_changed_body(m_empty, l_f_empty, I_z_empty, payload, p.payload_x + shift, k)
    body = dataclasses.replace(v, m=m, l_f=l_f, l_r=v.wheelbase - l_f, I_z=I_z,
                               I_y_s=payload_changed_pitch_inertia(v.I_y_s, v.I_z, I_z))
    h_cg = (v.m * p.h_cg + (payload - p.payload) * p.payload_height) / m
    sprung, sprung_new = v.m - v.m_a_f - v.m_a_r, m - v.m_a_f - v.m_a_r
    spring = [(v.static_wheel_loads()[i] * 2.0 - (v.m_a_f, v.m_a_r)[i] * GRAVITY) for i in (0, 1)]
    spring_new = [(body.static_wheel_loads()[i] * 2.0 - (v.m_a_f, v.m_a_r)[i] * GRAVITY) for i in (0, 1)]
    ratio_f, ratio_r = spring_new[0] / spring[0], spring_new[1] / spring[1]
    # the damping rate follows the square root of the spring rate's ratio, so c_s / k_s its inverse; the bars'
    # ratio q = k_arb / (2 k_s l_s^2) the inverse of the spring rate's ratio
    vehicle = dataclasses.replace(body, damper_time_constant_f=v.damper_time_constant_f / ratio_f ** 0.5,
                                  damper_time_constant_r=v.damper_time_constant_r / ratio_r ** 0.5,
                                  roll_stiffness_ratio_f=v.roll_stiffness_ratio_f / ratio_f,
                                  roll_stiffness_ratio_r=v.roll_stiffness_ratio_r / ratio_r)
    plant = dataclasses.replace(p, h_cg=h_cg, I_xx_s=p.I_xx_s * sprung_new / sprung,
                                k_s_f=p.k_s_f * ratio_f, k_s_r=p.k_s_r * ratio_r, payload=max(payload, 1e-9),
                                payload_x=p.payload_x + shift)
    changed = dataclasses.replace(truck, vehicle=vehicle, plant=plant)
    # the roll frequency, the roll lever and the tyres as the set states them, changed as the plant's change with
    # the payload
    frequency = v.body_roll_frequency * changed.body_roll_frequency / truck.body_roll_frequency
    lever = v.roll_lever * changed.roll_lever / truck.roll_lever
    slip = [stated * new / old for stated, new, old in zip((v.tyre_slip_stiffness_f, v.tyre_slip_stiffness_r),
                                                            changed.tyre_slip_stiffness, truck.tyre_slip_stiffness)]
    sigma = [stated * new / old for stated, new, old in zip((v.tyre_relaxation_length_f, v.tyre_relaxation_length_r),
                                                             changed.tyre_relaxation_length,
                                                             truck.tyre_relaxation_length)]
    return dataclasses.replace(changed, vehicle=dataclasses.replace(
        vehicle, body_roll_frequency=frequency, roll_lever=lever, tyre_slip_stiffness_f=slip[0],
        tyre_slip_stiffness_r=slip[1], tyre_relaxation_length_f=sigma[0], tyre_relaxation_length_r=sigma[1]))


def available_trucks() -> list[str]:
    """Names of the bundled trucks (a plant set in data/ that names its vehicle set)."""
    return sorted(p.stem for p in DATA_DIR.glob("*.toml") if "vehicle" in _read(p).get("meta", {}))


def _read(path: Path) -> dict:
    with path.open("rb") as stream:
        return tomllib.load(stream)


def load_truck(name: str) -> TruckDescription:
    """Load the vehicle set and plant set called `name` (e.g. "road_truck_18t")."""
    path = DATA_DIR / f"{name}.toml"
    if name not in available_trucks():
        raise ParameterError(f"truck '{name}' not found; available: {', '.join(available_trucks())}")
    data = _read(path)
    values = {k: v["value"] for k, v in data.items() if k != "meta"}
    plant = PlantParameters(**values)
    tyre = MagicFormulaTyre.load(load_scale=plant.tyre_load_scale, radius_scale=plant.tyre_radius_scale)
    return TruckDescription(name, load_vehicle_parameters(data["meta"]["vehicle"]), plant, tyre,
                            load_can_mapping(name))
