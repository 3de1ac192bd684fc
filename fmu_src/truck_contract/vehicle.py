"""Vehicle parameter sets: the masses, geometry and inertias both cores share (contract).

`VehicleParameters` holds the parameters of the estimator's model (docs/method.md sections
3.1 and 3.2) under their FMU names (section 6.1). Sets are TOML files in `vehicles/`, one
parameter a line with its value, SI unit and source. Every value is checked when a set is
loaded or built: a negative mass or a zero wheelbase raises `ParameterError` naming the
parameter and its admissible range, and axles heavier than the truck name both.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from pathlib import Path

from .constants import GRAVITY
from .parameter_fields import ParameterError, check_fields, quantity

VEHICLE_SET_DIR = Path(__file__).with_name("vehicles")


@dataclass(frozen=True)
class VehicleParameters:
    """Vehicle parameters of the estimator's model (docs/method.md sections 3.1, 3.2; FMU names of 6.1).

    The reference plant reads the same set for the parameters both models share."""

    # In-plane model, section 3.1
    m: float = quantity("kg", "Total mass", 500.0, strict=False, maximum=1e6)
    I_z: float = quantity("kg.m2", "Yaw inertia about the CG", 100.0, strict=False, maximum=1e8)
    l_f: float = quantity("m", "Distance CG to front axle", 0.2, strict=False, maximum=20.0)
    l_r: float = quantity("m", "Distance CG to rear axle", 0.2, strict=False, maximum=20.0)
    I_w_f: float = quantity("kg.m2", "Spin inertia of the front axle's wheels", 0.5, strict=False, maximum=1e5)
    I_w_r: float = quantity("kg.m2", "Spin inertia of the rear axle's wheels", 0.5, strict=False, maximum=1e5)
    r_w_f: float = quantity("m", "Effective rolling radius, front", 0.1, strict=False, maximum=3.0)
    r_w_r: float = quantity("m", "Effective rolling radius, rear", 0.1, strict=False, maximum=3.0)
    # Axle model, section 3.2
    m_a_f: float = quantity("kg", "Front axle (unsprung) mass", 10.0, strict=False, maximum=1e5)
    m_a_r: float = quantity("kg", "Rear axle (unsprung) mass", 10.0, strict=False, maximum=1e5)
    I_a_f: float = quantity("kg.m2", "Front axle roll inertia about its CG", 1.0, strict=False, maximum=1e6)
    I_a_r: float = quantity("kg.m2", "Rear axle roll inertia about its CG", 1.0, strict=False, maximum=1e6)
    l_t_f: float = quantity("m", "Front half track (axle CG to tyre contact, laterally)", 0.2, strict=False, maximum=5.0)
    l_t_r: float = quantity("m", "Rear half track (axle CG to tyre contact, laterally)", 0.2, strict=False, maximum=5.0)
    l_s_f: float = quantity("m", "Front half spring track (axle CG to spring line)", 0.05, strict=False, maximum=5.0)
    l_s_r: float = quantity("m", "Rear half spring track (axle CG to spring line)", 0.05, strict=False, maximum=5.0)
    h_a_f: float = quantity("m", "Front axle CG height above ground", 0.05, strict=False, maximum=3.0)
    h_a_r: float = quantity("m", "Rear axle CG height above ground", 0.05, strict=False, maximum=3.0)
    h_rc_f: float | None = quantity("m", "Front roll-centre height above ground", strict=False, maximum=5.0,
                                    default=None)  # None: at the axle CG (h_a_f), the paper's assumption 1
    h_rc_r: float | None = quantity("m", "Rear roll-centre height above ground", strict=False, maximum=5.0,
                                    default=None)
    f_rr: float = quantity("", "Rolling-resistance coefficient of the tyres (0: the paper's wheel equation)",
                           strict=False, maximum=0.1, default=0.0)
    roll_stiffness_ratio_f: float = quantity(
        "", "Front anti-roll bar roll stiffness over the springs' (0: none, paper assumption 4)", strict=False,
        maximum=50.0, default=0.0)
    roll_stiffness_ratio_r: float = quantity(
        "", "Rear anti-roll bar roll stiffness over the springs' (0: none, paper assumption 4)", strict=False,
        maximum=50.0, default=0.0)
    # Payload adaptation, section 5.5
    payload_gyration_radius: float = quantity(
        "m", "Yaw radius of gyration of a payload about its own CG (payload adaptation; 0: a point mass)",
        strict=False, maximum=10.0, default=0.0)
    # Dampers at the spring line, section 3.2: damping over spring rate per side
    damper_time_constant_f: float = quantity(
        "s", "Front dampers: damping rate over spring rate per side, c_s / k_s (0: no dampers, the paper's model)",
        strict=False, maximum=1.0, default=0.0)
    damper_time_constant_r: float = quantity(
        "s", "Rear dampers: damping rate over spring rate per side, c_s / k_s (0: no dampers, the paper's model)",
        strict=False, maximum=1.0, default=0.0)
    # The sprung body's roll mode, the regressor of the spring tracking's differences (section 5.6)
    body_roll_frequency: float = quantity(
        "Hz", "Natural frequency of the sprung body's roll on its suspension (spring tracking, section 5.6; 0: the "
        "spring-force difference follows a_y without lag)", strict=False, maximum=10.0, default=1.7)
    # Tyres of the wheel and tyre model, section 4.7 (observer 4). The defaults are a generic truck
    # tyre's, between the reference plant's two tyres; a tyre's own data is better (4.7)
    tyre_slip_stiffness_f: float = quantity(
        "", "Front tyres: longitudinal slip stiffness over the vertical load, C_x / F_z", 0.5, strict=False,
        maximum=100.0, default=6.0)
    tyre_slip_stiffness_r: float = quantity(
        "", "Rear tyres: longitudinal slip stiffness over the vertical load, C_x / F_z", 0.5, strict=False,
        maximum=100.0, default=6.0)
    tyre_relaxation_length_f: float = quantity(
        "m", "Front tyres: longitudinal relaxation length", 0.01, strict=False, maximum=10.0, default=0.4)
    tyre_relaxation_length_r: float = quantity(
        "m", "Rear tyres: longitudinal relaxation length", 0.01, strict=False, maximum=10.0, default=0.4)
    # The suspension's motion in the spring tracking (section 5.6) and the body's roll in the lateral balance (5.2)
    spring_frequency_f: float = quantity(
        "Hz", "Natural frequency of the front springs under their static load, sqrt(k_s g / F_s) / (2 pi) (spring "
        "tracking, section 5.6; 0: the axle accelerometers are not used there)", strict=False, maximum=10.0,
        default=1.13)
    spring_frequency_r: float = quantity(
        "Hz", "Natural frequency of the rear springs under their static load, sqrt(k_s g / F_s) / (2 pi) (spring "
        "tracking, section 5.6; 0: the axle accelerometers are not used there)", strict=False, maximum=10.0,
        default=1.13)
    roll_lever: float = quantity(
        "m", "Height of the sprung mass's CG, and of the accelerometer, above the roll axis and the pitch axis (the "
        "lateral force balance, section 5.2, and the wheels' ground acceleration, 5.7; 0: the body's roll and pitch "
        "accelerations are left out)", strict=False, maximum=5.0,
        default=0.85)
    I_y_s: float = quantity(
        "kg.m2", "Pitch inertia of the sprung body about its CG (the body's heave and pitch on both axles' springs in "
        "the spring tracking, section 5.7; 0: each axle's springs carry a body of their own)", strict=False,
        maximum=1e8, default=7.0e4)
    payload_roll_lever: float = quantity(
        "m", "Height of the payload's CG above the roll axis: the payload adaptation moves roll_lever with the "
        "weighed payload (section 5.5)", strict=False, maximum=10.0, default=1.04)
    # The rear twin tyres' scrub in the yaw balance (section 5.2)
    twin_spacing_r: float = quantity(
        "m", "Rear twin tyres: spacing of a pair, centre to centre (0: single tyres)", strict=False, maximum=2.0,
        default=0.0)

    def __post_init__(self) -> None:
        # The paper's assumption 1: roll centre at the axle CG, unless the set says otherwise.
        if self.h_rc_f is None:
            object.__setattr__(self, "h_rc_f", self.h_a_f)
        if self.h_rc_r is None:
            object.__setattr__(self, "h_rc_r", self.h_a_r)
        check_fields(self)
        # across fields (each one admissible): a sprung mass, so that the springs carry a load
        if not self.m_a_f + self.m_a_r < self.m:
            raise ParameterError(f"parameters 'm_a_f' + 'm_a_r' = {self.m_a_f + self.m_a_r:g} kg must be less than 'm' "
                                 f"= {self.m:g} kg: the axles' (unsprung) masses are part of the total mass")

    @property
    def wheelbase(self) -> float:
        """l_f + l_r [m]."""
        return self.l_f + self.l_r

    @property
    def front_axle_share(self) -> float:
        """Share of the weight the front axle carries at rest on flat ground, l_r / (l_f + l_r) [-]."""
        return self.l_r / self.wheelbase

    def static_wheel_loads(self) -> tuple[float, float]:
        """Static vertical force per wheel (front, rear) on flat ground [N]."""
        weight = self.m * GRAVITY
        return (weight * self.front_axle_share / 2.0, weight * (1.0 - self.front_axle_share) / 2.0)


def available_vehicles() -> list[str]:
    """Names of the bundled vehicle parameter sets."""
    return sorted(p.stem for p in VEHICLE_SET_DIR.glob("*.toml"))


def load_vehicle_parameters(name_or_path: str | Path) -> VehicleParameters:
    """Load and check a vehicle parameter set (bundled name or path to a TOML file).

    Each entry is `name = { value = ..., unit = "...", source = "..." }`; the unit must be
    the field's SI unit, so that a set written in other units is refused, not misread.
    """
    path = Path(name_or_path)
    if not path.suffix:
        path = VEHICLE_SET_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        raise ParameterError(f"parameter set '{name_or_path}' not found (looked for {path}); "
                             f"bundled sets: {', '.join(available_vehicles())}")
    with path.open("rb") as stream:
        try:
            data = tomllib.load(stream)
        except tomllib.TOMLDecodeError as exc:
            raise ParameterError(f"parameter set {path} is not valid TOML: {exc}") from exc
    entries = {k: v for k, v in data.items() if k != "meta"}
    known = {f.name: f for f in dataclasses.fields(VehicleParameters)}
    values: dict[str, float] = {}
    for name, entry in entries.items():
        if name not in known:
            raise ParameterError(f"{path.name}: unknown parameter '{name}'")
        if not isinstance(entry, dict) or "value" not in entry or "unit" not in entry:
            raise ParameterError(f"{path.name}: parameter '{name}' needs a value and a unit")
        if entry["unit"] != known[name].metadata["unit"]:
            raise ParameterError(f"{path.name}: parameter '{name}' is given in '{entry['unit']}', "
                                 f"expected '{known[name].metadata['unit']}'")
        if not entry.get("source"):
            raise ParameterError(f"{path.name}: parameter '{name}' has no source")
        values[name] = entry["value"]
    missing = [n for n, f in known.items()
               if n not in values and f.default is dataclasses.MISSING]
    if missing:
        raise ParameterError(f"{path.name}: missing parameters {', '.join(missing)}")
    return VehicleParameters(**values)
