"""The estimator's own settings: observer type, gains and reconstruction options.

`ObserverSettings` holds what the estimator needs beyond the vehicle (docs/method.md
sections 4 and 5): the observer's choices and one frozen dataclass per feature (gains, Kalman
differentiator, yaw model, wheel model, spring tracking, lateral filter, payload adaptation,
limits), which the filters take whole. Each field is one FMU parameter of section 6.1, under its
name, declaring its unit, meaning and admissible range once (`truck_contract.parameter_fields`);
hosts, presets and campaign files give the flat names (`ObserverSettings.from_values`). The
fields' order is free: the value references are `interface.VALUE_REFERENCES`. Named presets
(`presets.toml`: the paper's gains, the gains for CAN signals) are one name away.
"""

from __future__ import annotations

import dataclasses
import functools
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from truck_contract.algebra import fmin, select, sqrt
from truck_contract.codes import Discretisation, LateralMode, Observer
from truck_contract.parameter_fields import ParameterError, check_fields, choice, count, quantity, switch

from .tuning import LEVANT_ALPHA, LEVANT_LAMBDA

PRESET_FILE = Path(__file__).with_name("presets.toml")
PAPER_PRESET = "paper"  # the paper's gains; also the name of the SSP's parameter set of the paper's set-up


# The admissible gains, each bounded on both sides: the implicit step divides by h K or
# h^2 alpha, and gains far beyond a signal's bounds only amplify its noise (section 4.2).
GAIN_K = dict(minimum=1e-3, strict=False, maximum=1e6)       # rad/s2
GAIN_ALPHA = dict(minimum=1e-3, strict=False, maximum=1e8)   # rad/s3
GAIN_LAMBDA = dict(minimum=1e-3, strict=False, maximum=1e4)  # (rad/s)^(1/2)/s
GAIN_BOUND = dict(minimum=1e-3, strict=False, maximum=1e7)   # rad/s3, alpha = 1.1 L stays within GAIN_ALPHA


def _settings_group(cls):
    """A feature's settings: a frozen dataclass of parameter fields, checked when it is made."""
    cls.__post_init__ = check_fields
    return dataclass(frozen=True)(cls)


@_settings_group
class Gains:
    """The sliding-mode observers' gains (sections 4.1, 4.2, 4.4)."""

    # First-order gains: must exceed the bound of the unknown part (paper (14)).
    K_r: float = quantity("rad/s2", "First-order gain, yaw rate", **GAIN_K, default=2.0)
    K_wf: float = quantity("rad/s2", "First-order gain, front wheel speed", **GAIN_K, default=100.0)
    K_wr: float = quantity("rad/s2", "First-order gain, rear wheel speed", **GAIN_K, default=100.0)
    tau_eq: float = quantity("s", "Equivalent-injection filter time constant (0: raw)", strict=False,
                             maximum=10.0, default=0.0)
    # Super-twisting gains (section 4.4): 0, the default, derives them from the bound L of the
    # channel's second derivative by Levant's rule, alpha = 1.1 L and lambda = 1.5 sqrt(L); a
    # value > 0 is taken as it is (the paper's alpha = 600, lambda = 40: preset `paper`).
    alpha_r: float = quantity("rad/s3", "Super-twisting alpha, yaw rate", **GAIN_ALPHA, default=0.0,
                              zero_means="1.1 L_r, Levant's rule")
    alpha_wf: float = quantity("rad/s3", "Super-twisting alpha, front wheel speed", **GAIN_ALPHA, default=0.0,
                               zero_means="1.1 L_wf, Levant's rule")
    alpha_wr: float = quantity("rad/s3", "Super-twisting alpha, rear wheel speed", **GAIN_ALPHA, default=0.0,
                               zero_means="1.1 L_wr, Levant's rule")
    lambda_r: float = quantity("", "Super-twisting lambda, yaw rate [(rad/s)^(1/2)/s]", **GAIN_LAMBDA, default=0.0,
                               zero_means="1.5 sqrt(L_r), Levant's rule")
    lambda_wf: float = quantity("", "Super-twisting lambda, front wheel [(rad/s)^(1/2)/s]", **GAIN_LAMBDA,
                                default=0.0, zero_means="1.5 sqrt(L_wf), Levant's rule")
    lambda_wr: float = quantity("", "Super-twisting lambda, rear wheel [(rad/s)^(1/2)/s]", **GAIN_LAMBDA,
                                default=0.0, zero_means="1.5 sqrt(L_wr), Levant's rule")
    # The bounds the gains are derived from (section 4.4): measured on the project's plant, the
    # best trade between lag and the CAN signals' noise over every manoeuvre and both trucks.
    L_r: float = quantity("rad/s3", "Bound of |d2 yaw_rate/dt2| the super-twisting gains are derived from",
                          **GAIN_BOUND, default=2.0)
    L_wf: float = quantity("rad/s3", "Bound of |d2 omega_f/dt2| the super-twisting gains are derived from",
                           **GAIN_BOUND, default=30.0)
    L_wr: float = quantity("rad/s3", "Bound of |d2 omega_r/dt2| the super-twisting gains are derived from",
                           **GAIN_BOUND, default=30.0)

    @functools.cached_property  # read at every step
    def K(self) -> tuple[float, float, float]:
        return (self.K_r, self.K_wf, self.K_wr)

    @functools.cached_property  # read at every step
    def L(self) -> tuple[float, float, float]:
        """Bounds of the channels' second derivatives [rad/s3], order yaw rate, omega_f, omega_r."""
        return (self.L_r, self.L_wf, self.L_wr)

    @functools.cached_property  # read at every step
    def alpha(self) -> tuple[float, float, float]:
        """The super-twisting alpha per channel [rad/s3]: the parameter, or 1.1 L where it is 0."""
        return tuple(select(a > 0.0, a, LEVANT_ALPHA * L)
                     for a, L in zip((self.alpha_r, self.alpha_wf, self.alpha_wr), self.L))

    @functools.cached_property  # read at every step
    def lambda_(self) -> tuple[float, float, float]:
        """The super-twisting lambda per channel [(rad/s)^(1/2)/s]: the parameter, or 1.5 sqrt(L) where it is 0."""
        return tuple(select(lam > 0.0, lam, LEVANT_LAMBDA * sqrt(L))
                     for lam, L in zip((self.lambda_r, self.lambda_wf, self.lambda_wr), self.L))


@_settings_group
class KalmanDifferentiator:
    """Observer 4's Kalman differentiator of the yaw rate (section 4.5); the held-frame rule of every Kalman filter."""

    q_r: float = quantity("", "Kalman differentiator: intensity of the white d3 yaw_rate/dt3 [rad2/s7]", 1e-6,
                          strict=False, maximum=1e6, default=3.0)
    noise_r: float = quantity("rad/s", "Kalman differentiator: noise of yaw_rate, 1 sigma", 1e-6, strict=False,
                              maximum=1.0, default=0.002)
    hold_max: float = quantity("s", "Kalman filters (yaw rate, spring tracking): a value repeated within this "
                               "time is a held frame", strict=False, maximum=10.0, default=0.1)


@_settings_group
class YawModel:
    """The single-track model in observer 4's yaw filter (section 4.6)."""

    yaw_model: bool = switch(
        "Observer 4: the single-track model as a second measurement of d yaw_rate/dt (weights learnt)", True)
    noise_yaw_model: float = quantity("rad/s2", "Single-track yaw model: its error, 1 sigma", 1e-6, strict=False,
                                      maximum=1e3, default=0.01)
    q_yaw_model_slip: float = quantity("", "Single-track yaw model: random walk of the slip weights [1/s5]", 1e-15,
                                       strict=False, maximum=1e6, default=0.1)
    q_yaw_model_a_y: float = quantity("", "Single-track yaw model: random walk of the a_y weight [rad2/(m2.s)]",
                                      1e-15, strict=False, maximum=1e6, default=1e-4)
    q_yaw_model_bias: float = quantity("", "Single-track yaw model: random walk of its offset [rad2/s5]", 1e-15,
                                       strict=False, maximum=1e6, default=1e-4)


@_settings_group
class WheelModel:
    """The wheel and tyre model in observer 4's wheel filters (section 4.7)."""

    wheel_model: bool = switch(
        "Observer 4: the wheel speeds filtered with the measured torques and a tyre relaxation model", True)
    q_wheel_model: float = quantity("", "Wheel and tyre model: white d2F/dt2 per squared axle load [1/s3]", 1e-12,
                                    strict=False, maximum=1e6, default=1.0)
    noise_T: float = quantity("N.m", "Wheel and tyre model: noise of the axle torques T_f, T_r, 1 sigma", 1e-6,
                              strict=False, maximum=1e6, default=100.0)
    noise_omega: float = quantity("rad/s", "Wheel and tyre model: noise of the wheel speeds, 1 sigma", 1e-6,
                                  strict=False, maximum=1.0, default=1e-3)
    q_wheel_model_bias: float = quantity("", "Wheel and tyre model: random walk of its offset per squared axle load "
                                         "[1/s]", 1e-15, strict=False, maximum=1e3, default=1e-5)


@_settings_group
class SpringTracking:
    """The spring forces between their CAN frames (section 5.6): intensities per squared static axle load."""

    spring_tracking: bool = switch(
        "Track the spring forces between their frames (sum: Kalman, difference: regression on a_y)", True)
    noise_F_s: float = quantity("N", "Spring-force tracking: noise of one spring force, 1 sigma", 1e-3,
                                strict=False, maximum=1e6, default=70.0)
    q_F_s_sum: float = quantity("", "Spring-force tracking: white d3(F_s_l + F_s_r)/dt3 per squared axle load [1/s5]",
                                1e-12, strict=False, maximum=1e6, default=2.25)
    q_F_s_gain: float = quantity("", "Spring-force tracking: random walk of the gain G per squared roll load "
                                 "[s3/m2]", 1e-15, strict=False, maximum=1e3, default=2.5e-7)
    q_F_s_level: float = quantity("", "Spring-force tracking: random walk of the remainder r per squared roll "
                                  "load [1/s]", 1e-15, strict=False, maximum=1e3, default=2.25e-6)
    q_F_s_rate: float = quantity("", "Spring-force tracking: random walk of dr/dt per squared roll load [1/s3]",
                                 1e-15, strict=False, maximum=1e3, default=1e-4)


@_settings_group
class LateralFilter:
    """The lateral forces following their load (section 5.8)."""

    lateral_filter: bool = switch(
        "Lateral mode: each axle's lateral force filtered as its load times a smooth force-to-load ratio", True)
    q_lateral_filter: float = quantity("", "Lateral force filter: white d2(F_y / F_z)/dt2 [1/s3]", 1e-12,
                                       strict=False, maximum=1e6, default=0.5)
    noise_a_y: float = quantity("m/s2", "Lateral force filter: noise of a_y, 1 sigma", 1e-6, strict=False,
                                maximum=10.0, default=0.02)


@_settings_group
class PayloadAdaptation:
    """The payload adaptation (section 5.5)."""

    payload_adaptation: bool = switch(
        "Adapt m, l_f, l_r and I_z to the sprung weight the air springs measure", True)
    payload_time_constant: float = quantity("s", "Payload adaptation: averaging time of the spring forces",
                                            0.01, strict=False, maximum=1e4, default=5.0)
    payload_a_x_max: float = quantity("m/s2", "Payload adaptation: largest |a_x| at which the springs are read",
                                      maximum=10.0, default=0.5)


@_settings_group
class Limits:
    """The reconstruction's limits (section 5, and the bad-input rules of truck_contract.signals.Status)."""

    delta_min: float = quantity("rad", "Paper mode straight-line threshold", 1e-6, strict=False,
                                maximum=0.5, default=1e-3)  # > 0: the paper mode divides by sin(delta)
    delta_max: float = quantity("rad", "Largest steering angle accepted", maximum=1.4, default=1.0)
    v_standstill: float = quantity("m/s", "Standstill wheel-speed threshold", strict=False,
                                   maximum=10.0, default=0.3)


@dataclass(frozen=True)
class ObserverSettings:
    """Observer type, scheme and one group of settings per feature (sections 4, 5; names of section 6.1).

    The parameters are the fields of the groups and the choices here, each under its FMU name (the
    names are unique across the groups): `from_values` builds the settings from those flat names,
    `values` gives them back.
    """

    observer: int = choice("Observer type", Observer, Observer.KALMAN_YAW)
    lateral_mode: int = choice("Lateral reconstruction", LateralMode, LateralMode.LATERAL)
    wheel_moments: bool = switch(
        "Yaw balance: the yaw moment of the left and right wheels' unequal forces (rolling resistance, the steered "
        "wheels' lateral forces)", True)
    discretisation: int = choice("Discretisation of the sign terms (section 4.3)", Discretisation,
                                 Discretisation.IMPLICIT)
    lead_compensation: bool = switch(
        "Implicit scheme: extrapolate the estimate by half a step (removes its h/2 lag)", True)
    n_substeps: int = count("Internal sub-steps per communication step", 1, 1000, 1)
    gains: Gains = field(default_factory=Gains)
    kalman: KalmanDifferentiator = field(default_factory=KalmanDifferentiator)
    yaw: YawModel = field(default_factory=YawModel)
    wheels: WheelModel = field(default_factory=WheelModel)
    springs: SpringTracking = field(default_factory=SpringTracking)
    lateral: LateralFilter = field(default_factory=LateralFilter)
    payload: PayloadAdaptation = field(default_factory=PayloadAdaptation)
    limits: Limits = field(default_factory=Limits)

    def __post_init__(self) -> None:
        check_fields(self)  # the choices here; each group checks its own fields

    @classmethod
    def from_values(cls, **values) -> ObserverSettings:
        """The settings of the FMU parameter values `values` (by name; a name left out takes its default).

        Raises ParameterError listing every value out of range, or the names that are no parameter."""
        unknown = set(values) - set(PARAMETER_FIELDS)
        if unknown:
            raise ParameterError(f"unknown observer settings: {', '.join(sorted(unknown))} (no FMU parameter of the "
                                 "estimator's settings, docs/method.md section 6.1)")
        errors, groups = [], {}
        for name, group in GROUPS.items():
            try:
                groups[name] = group(**{f.name: values[f.name] for f in dataclasses.fields(group) if f.name in values})
            except ParameterError as exc:
                errors.append(str(exc))
        try:
            settings = cls(**{name: value for name, value in values.items() if name in cls.__dataclass_fields__},
                           **groups)
        except ParameterError as exc:
            errors.insert(0, str(exc))
        if errors:
            raise ParameterError("; ".join(errors))
        return settings

    def values(self) -> dict:
        """{FMU parameter name: value} of every setting."""
        return {name: getattr(getattr(self, group) if group else self, name) for name, group in PARAMETER_GROUP.items()}


GROUPS = {f.name: f.default_factory for f in dataclasses.fields(ObserverSettings) if "kind" not in f.metadata}
"""The feature groups of the settings: {attribute name: its frozen dataclass}."""
PARAMETER_GROUP = {f.name: "" for f in dataclasses.fields(ObserverSettings) if "kind" in f.metadata} | {
    f.name: name for name, group in GROUPS.items() for f in dataclasses.fields(group)}
"""{FMU parameter name: the group attribute that holds it ("": ObserverSettings itself)}."""
PARAMETER_FIELDS = {name: (GROUPS[group] if group else ObserverSettings).__dataclass_fields__[name]
                    for name, group in PARAMETER_GROUP.items()}
"""{FMU parameter name: its dataclass field (unit, meaning, range)}, every parameter of the settings."""


def super_twisting_gains(settings: ObserverSettings) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(alpha [rad/s3], lambda [(rad/s)^(1/2)/s]) per channel, as the observers take them (what the FMUs log)."""
    return settings.gains.alpha, settings.gains.lambda_


def levant_bound(alpha: float, lambda_: float) -> float:
    """Largest Lipschitz constant L of dx/dt for which (alpha, lambda) satisfy section 4.2.

    Levant (1998): alpha > L and lambda^2 >= 4 L (alpha + L) / (alpha - L); the second
    holds for 4 L^2 + (4 alpha + lambda^2) L - lambda^2 alpha <= 0 [L in rad/s3].
    """
    b = 4.0 * alpha + lambda_ ** 2
    root = (-b + sqrt(b * b + 16.0 * lambda_ ** 2 * alpha)) / 8.0
    return fmin(root, alpha)


def available_presets() -> list[str]:
    """Names of the observer presets of `presets.toml`."""
    with PRESET_FILE.open("rb") as stream:
        return sorted(tomllib.load(stream))


def observer_preset(name: str) -> dict:
    """The FMU parameter values of the preset `name` (its `label` under the key "label")."""
    with PRESET_FILE.open("rb") as stream:
        presets = tomllib.load(stream)
    if name not in presets:
        raise ParameterError(f"observer preset '{name}' not found; presets: {', '.join(sorted(presets))}")
    preset = presets[name]
    ObserverSettings.from_values(**preset["parameters"])  # refuse a preset out of range where it is read
    return preset
