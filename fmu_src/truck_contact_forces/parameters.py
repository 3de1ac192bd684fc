"""Vehicle parameters and observer settings, with units, ranges and loading from data files.

The vehicle parameters are those of SPEC 3 (bicycle model with wheel dynamics, SPEC 3.1;
axle model, SPEC 3.2) under the FMU names of SPEC 6.1. Parameter sets are TOML files in
`parameter_sets/`, one field a line, each with its value, unit and source. Every value is
checked when a set is loaded or built: a negative mass, a zero wheelbase or an impossible
gain raises `ParameterError` naming the parameter.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

PARAMETER_SET_DIR = Path(__file__).with_name("parameter_sets")


class ParameterError(ValueError):
    """A parameter is missing, has the wrong unit or is out of its physical range."""


def _quantity(unit: str, description: str, minimum: float = 0.0, *, strict: bool = True,
              maximum: float = math.inf, default: Any = dataclasses.MISSING) -> Any:
    """A dataclass field with its unit, description and admissible range in the metadata."""
    return field(default=default, metadata=dict(
        unit=unit, description=description, minimum=minimum, strict=strict, maximum=maximum))


def _choice(description: str, choices: dict[int, str], default: int) -> Any:
    """An integer setting that takes one of `choices` (value -> meaning)."""
    return field(default=default, metadata=dict(unit="", description=description, choices=choices))


def field_errors(obj: Any) -> list[str]:
    """One message per field of `obj` outside its declared range (empty if all are valid)."""
    errors = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        meta = f.metadata
        if "choices" in meta:
            if isinstance(value, bool) or not isinstance(value, int) or value not in meta["choices"]:
                allowed = ", ".join(f"{k} ({v})" for k, v in meta["choices"].items())
                errors.append(f"parameter '{f.name}' = {value!r} is not one of {allowed}")
            continue
        if meta.get("boolean"):
            if not isinstance(value, bool):
                errors.append(f"parameter '{f.name}' = {value!r} must be true or false")
            continue
        if meta.get("integer"):
            if isinstance(value, bool) or not isinstance(value, int) or value < meta["minimum"]:
                errors.append(f"parameter '{f.name}' = {value!r} must be an integer >= {meta['minimum']}")
            continue
        unit = f" {meta['unit']}" if meta["unit"] else ""
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            errors.append(f"parameter '{f.name}' = {value!r}{unit} is not a finite number")
            continue
        low, high = meta["minimum"], meta["maximum"]
        too_low = value <= low if meta["strict"] else value < low
        if too_low or value > high:
            bound = f"> {low:g}" if meta["strict"] else f">= {low:g}"
            if math.isfinite(high):
                bound += f" and <= {high:g}"
            errors.append(f"parameter '{f.name}' = {value:g}{unit} is out of range: "
                          f"{meta['description'].lower()} must be {bound}{unit}")
    return errors


def _check_fields(obj: Any) -> None:
    """Raise ParameterError listing every field of `obj` outside its declared range."""
    errors = field_errors(obj)
    if errors:
        raise ParameterError("; ".join(errors))


@dataclass(frozen=True)
class VehicleParameters:
    """Vehicle parameters of the estimator's model (SPEC 3.1, 3.2; names of SPEC 6.1)."""

    # In-plane model, SPEC 3.1
    m: float = _quantity("kg", "Total mass", maximum=1e6)
    I_z: float = _quantity("kg.m2", "Yaw inertia about the CG", maximum=1e8)
    l_f: float = _quantity("m", "Distance CG to front axle", maximum=50.0)
    l_r: float = _quantity("m", "Distance CG to rear axle", maximum=50.0)
    I_w_f: float = _quantity("kg.m2", "Spin inertia of the front axle's wheels", maximum=1e5)
    I_w_r: float = _quantity("kg.m2", "Spin inertia of the rear axle's wheels", maximum=1e5)
    r_w_f: float = _quantity("m", "Effective rolling radius, front", maximum=5.0)
    r_w_r: float = _quantity("m", "Effective rolling radius, rear", maximum=5.0)
    # Axle model, SPEC 3.2
    m_a_f: float = _quantity("kg", "Front axle (unsprung) mass", maximum=1e5)
    m_a_r: float = _quantity("kg", "Rear axle (unsprung) mass", maximum=1e5)
    I_a_f: float = _quantity("kg.m2", "Front axle roll inertia about its CG", maximum=1e6)
    I_a_r: float = _quantity("kg.m2", "Rear axle roll inertia about its CG", maximum=1e6)
    l_t_f: float = _quantity("m", "Front half track (axle CG to tyre contact, laterally)", maximum=10.0)
    l_t_r: float = _quantity("m", "Rear half track (axle CG to tyre contact, laterally)", maximum=10.0)
    l_s_f: float = _quantity("m", "Front half spring track (axle CG to spring line)", maximum=10.0)
    l_s_r: float = _quantity("m", "Rear half spring track (axle CG to spring line)", maximum=10.0)
    h_a_f: float = _quantity("m", "Front axle CG height above ground", maximum=5.0)
    h_a_r: float = _quantity("m", "Rear axle CG height above ground", maximum=5.0)
    h_rc_f: float = _quantity("m", "Front roll-centre height above ground", strict=False, maximum=5.0,
                              default=math.nan)
    h_rc_r: float = _quantity("m", "Rear roll-centre height above ground", strict=False, maximum=5.0,
                              default=math.nan)
    f_rr: float = _quantity("", "Rolling-resistance coefficient of the tyres (0: the paper's wheel equation)",
                            strict=False, maximum=0.1, default=0.0)
    roll_stiffness_ratio_f: float = _quantity(
        "", "Front anti-roll bar roll stiffness over the springs' (0: none, paper assumption 4)", strict=False,
        maximum=50.0, default=0.0)
    roll_stiffness_ratio_r: float = _quantity(
        "", "Rear anti-roll bar roll stiffness over the springs' (0: none, paper assumption 4)", strict=False,
        maximum=50.0, default=0.0)

    def __post_init__(self) -> None:
        # The paper's assumption 1: roll centre at the axle CG, unless the set says otherwise.
        if isinstance(self.h_rc_f, float) and math.isnan(self.h_rc_f):
            object.__setattr__(self, "h_rc_f", self.h_a_f)
        if isinstance(self.h_rc_r, float) and math.isnan(self.h_rc_r):
            object.__setattr__(self, "h_rc_r", self.h_a_r)
        _check_fields(self)

    @property
    def wheelbase(self) -> float:
        """l_f + l_r [m]."""
        return self.l_f + self.l_r

    def static_wheel_loads(self, g: float = 9.81) -> tuple[float, float]:
        """Static vertical force per wheel (front, rear) on flat ground [N]."""
        return (self.m * g * self.l_r / self.wheelbase / 2.0,
                self.m * g * self.l_f / self.wheelbase / 2.0)


OBSERVER_TYPES = {1: "first-order sliding mode", 2: "super-twisting differentiator",
                  3: "super-twisting observer with known torque input"}
LATERAL_MODES = {1: "paper", 2: "lateral"}
DISCRETISATIONS = {1: "implicit", 2: "explicit (paper-faithful)"}


@dataclass(frozen=True)
class ObserverSettings:
    """Observer type, gains and reconstruction options (SPEC 4, 5; names of SPEC 6.1)."""

    observer: int = _choice("Observer type", OBSERVER_TYPES, 2)
    lateral_mode: int = _choice("Lateral reconstruction", LATERAL_MODES, 2)
    discretisation: int = _choice("Discretisation of the sign terms (SPEC 4.3)", DISCRETISATIONS, 1)
    lead_compensation: bool = field(default=True, metadata=dict(
        unit="", boolean=True, description="Implicit scheme: extrapolate the estimate by half a step (removes its h/2 lag)"))
    n_substeps: int = field(default=1, metadata=dict(
        unit="", description="Internal sub-steps per communication step", integer=True, minimum=1))
    # First-order gains: must exceed the bound of the unknown part (paper (14)).
    K_r: float = _quantity("rad/s2", "First-order gain, yaw rate", default=2.0)
    K_wf: float = _quantity("rad/s2", "First-order gain, front wheel speed", default=100.0)
    K_wr: float = _quantity("rad/s2", "First-order gain, rear wheel speed", default=100.0)
    tau_eq: float = _quantity("s", "Equivalent-injection filter time constant (0: raw)", strict=False,
                              maximum=10.0, default=0.0)
    # Super-twisting gains: the paper's alpha = 600, lambda = 40 (section III.B).
    alpha_r: float = _quantity("rad/s3", "Super-twisting alpha, yaw rate", default=600.0)
    alpha_wf: float = _quantity("rad/s3", "Super-twisting alpha, front wheel speed", default=600.0)
    alpha_wr: float = _quantity("rad/s3", "Super-twisting alpha, rear wheel speed", default=600.0)
    lambda_r: float = _quantity("", "Super-twisting lambda, yaw rate [(rad/s)^(1/2)/s]", default=40.0)
    lambda_wf: float = _quantity("", "Super-twisting lambda, front wheel [(rad/s)^(1/2)/s]", default=40.0)
    lambda_wr: float = _quantity("", "Super-twisting lambda, rear wheel [(rad/s)^(1/2)/s]", default=40.0)
    # Reconstruction limits (SPEC 5, and the bad-input policy of signals.Status).
    delta_min: float = _quantity("rad", "Paper mode straight-line threshold", strict=False,
                                 maximum=0.5, default=1e-3)
    delta_max: float = _quantity("rad", "Largest steering angle accepted", maximum=1.4, default=1.0)
    v_standstill: float = _quantity("m/s", "Standstill wheel-speed threshold", strict=False,
                                    maximum=10.0, default=0.3)

    def __post_init__(self) -> None:
        _check_fields(self)

    @property
    def K(self) -> tuple[float, float, float]:
        return (self.K_r, self.K_wf, self.K_wr)

    @property
    def alpha(self) -> tuple[float, float, float]:
        return (self.alpha_r, self.alpha_wf, self.alpha_wr)

    @property
    def lambda_(self) -> tuple[float, float, float]:
        return (self.lambda_r, self.lambda_wf, self.lambda_wr)


def levant_bound(alpha: float, lambda_: float) -> float:
    """Largest Lipschitz constant L of dx/dt for which (alpha, lambda) satisfy SPEC 4.2.

    Levant (1998): alpha > L and lambda^2 >= 4 L (alpha + L) / (alpha - L); the second
    holds for 4 L^2 + (4 alpha + lambda^2) L - lambda^2 alpha <= 0 [L in rad/s3].
    """
    b = 4.0 * alpha + lambda_ ** 2
    root = (-b + math.sqrt(b * b + 16.0 * lambda_ ** 2 * alpha)) / 8.0
    return min(root, alpha)


def available_parameter_sets() -> list[str]:
    """Names of the bundled vehicle parameter sets."""
    return sorted(p.stem for p in PARAMETER_SET_DIR.glob("*.toml"))


def load_vehicle_parameters(name_or_path: str | Path) -> VehicleParameters:
    """Load and check a vehicle parameter set (bundled name or path to a TOML file).

    Each entry is `name = { value = ..., unit = "...", source = "..." }`; the unit must be
    the field's SI unit, so that a set written in other units is refused, not misread.
    """
    path = Path(name_or_path)
    if not path.suffix:
        path = PARAMETER_SET_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        raise ParameterError(f"parameter set '{name_or_path}' not found (looked for {path}); "
                             f"bundled sets: {', '.join(available_parameter_sets())}")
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
