"""The C99 estimator core (fmu_src/native_estimator/estimator_core.c) is bitwise identical to the Python core.

`estimator_core.c` and the test-only wrapper `tests/native/core_shim.c` are compiled with gcc
(the flags of the native FMU, `fmu_build.native_fmu.CFLAGS`: C99, -O3, -Wall -Wextra -Werror,
-ffp-contract=off, -fno-fast-math) into a shared library in a temporary folder, against a `model_parameters.h`
generated there by `fmu_build.native_tables`, and loaded with ctypes. `core_run` runs
`estimator_init` and then `estimator_update` row by row; `ContactForceEstimator.update` gets
the same rows. Compared per row, on the raw bits of the float64 values (so -0.0 against 0.0
and NaN payloads count): the eight forces, the three derivative estimates, the status, the
bad-input mask (bit i: input i) and whether the sample was refused (Python ValueError, C -1).

Cases: the paper scenario at 1, 5 and 10 ms with every observer configuration of
`harness/scenarios/paper_constant_steer.toml` and its sub-step, tau_eq and paper-lateral-mode
variants; the committed reference inputs of the estimator; a stream of bad samples (NaN, +-inf,
out of range, steering beyond delta_max, standstill, reversing, repeated and backward times,
a non-finite reconstruction); random settings on a noisy paper signal. Plus: the win64 compiler
builds the core.
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fmu_build.native_fmu import CFLAGS
from truck_contact_forces.estimator import ContactForceEstimator
from truck_contact_forces.settings import ObserverSettings
from truck_contract.signals import INPUT_LIMITS, INPUT_NAMES, FORCE_NAMES
from truck_contract.vehicle import VehicleParameters

ROOT = Path(__file__).resolve().parents[1]
NATIVE = ROOT / "fmu_src" / "native_estimator"
CORE_C = NATIVE / "estimator_core.c"
SHIM_C = ROOT / "tests" / "native" / "core_shim.c"
N_INPUTS, N_FORCES, N_DERIVATIVES = len(INPUT_NAMES), len(FORCE_NAMES), 3

# The field order core_shim.c reads its arrays in (that of the dataclasses and so of model_parameters.h).
SHIM_VEHICLE_FIELDS = ("m", "I_z", "l_f", "l_r", "I_w_f", "I_w_r", "r_w_f", "r_w_r", "m_a_f", "m_a_r", "I_a_f",
                       "I_a_r", "l_t_f", "l_t_r", "l_s_f", "l_s_r", "h_a_f", "h_a_r", "h_rc_f", "h_rc_r", "f_rr",
                       "roll_stiffness_ratio_f", "roll_stiffness_ratio_r", "payload_gyration_radius",
                       "damper_time_constant_f", "damper_time_constant_r", "tyre_slip_stiffness_f",
                       "tyre_slip_stiffness_r", "tyre_relaxation_length_f", "tyre_relaxation_length_r",
                       "body_roll_frequency", "spring_frequency_f", "spring_frequency_r", "roll_lever",
                       "I_y_s", "payload_roll_lever", "twin_spacing_r")
SHIM_SETTINGS_FIELDS = ("observer", "lateral_mode", "discretisation", "lead_compensation", "n_substeps", "K_r",
                        "K_wf", "K_wr", "tau_eq", "alpha_r", "alpha_wf", "alpha_wr", "lambda_r", "lambda_wf",
                        "lambda_wr", "delta_min", "delta_max", "v_standstill", "L_r", "L_wf", "L_wr",
                        "payload_adaptation", "payload_time_constant", "payload_a_x_max", "q_r", "noise_r",
                        "hold_max", "spring_tracking", "noise_F_s", "q_F_s_sum", "q_F_s_gain", "q_F_s_level",
                        "q_F_s_rate", "yaw_model", "noise_yaw_model", "q_yaw_model_slip", "q_yaw_model_a_y",
                        "q_yaw_model_bias", "wheel_model", "q_wheel_model", "noise_T", "noise_omega",
                        "q_wheel_model_bias", "lateral_filter", "q_lateral_filter", "noise_a_y", "wheel_moments")


# -- build and call the C core ------------------------------------------------------------------

def write_generated(folder: Path) -> Path:
    """The core's generated files in `folder`: model_parameters.h and the equations (fmu_build.equations)."""
    from fmu_build.equations import write_equations
    from fmu_build.native_tables import model_parameters_h
    (folder / "model_parameters.h").write_text(model_parameters_h())
    write_equations(folder)
    return folder


@pytest.fixture(scope="session")
def core_lib(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("gcc not found: the C core cannot be built")
    build = write_generated(tmp_path_factory.mktemp("native_core"))
    library = build / "core_shim.so"
    command = ["gcc", *CFLAGS, "-shared", "-fPIC", f"-I{build}", f"-I{NATIVE}", str(CORE_C), str(SHIM_C),
               "-o", str(library), "-lm"]
    result = subprocess.run(command, capture_output=True, text=True)
    assert result.returncode == 0, f"{' '.join(command)}\n{result.stdout}{result.stderr}"
    lib = ctypes.CDLL(str(library))
    doubles = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS")
    ints = np.ctypeslib.ndpointer(np.intc, flags="C_CONTIGUOUS")
    unsigneds = np.ctypeslib.ndpointer(np.uintc, flags="C_CONTIGUOUS")
    lib.core_run.restype = ctypes.c_int
    lib.core_run.argtypes = [doubles, doubles, ctypes.c_int, doubles, doubles, doubles, doubles, ints, unsigneds,
                             ints]
    lib.core_has_sample_at.restype = ctypes.c_int
    lib.core_has_sample_at.argtypes = [doubles, doubles, ctypes.c_double, doubles, ctypes.c_double]
    assert lib.core_input_count() == N_INPUTS and lib.core_force_count() == N_FORCES
    return lib


def vehicle_values(vehicle: VehicleParameters, **override) -> np.ndarray:
    values = {**dataclasses.asdict(vehicle), **override}  # h_rc already resolved by VehicleParameters
    return np.array([float(values[name]) for name in SHIM_VEHICLE_FIELDS])


def settings_values(settings: ObserverSettings) -> np.ndarray:
    values = settings.values()
    return np.array([float(values[name]) for name in SHIM_SETTINGS_FIELDS])


def run_c(lib, vehicle, settings, times, inputs, vehicle_array=None) -> dict:
    times = np.ascontiguousarray(times, dtype=np.float64)
    inputs = np.ascontiguousarray(inputs, dtype=np.float64)
    n = times.size
    assert inputs.shape == (n, N_INPUTS)
    out = dict(forces=np.zeros((n, N_FORCES)), derivatives=np.zeros((n, N_DERIVATIVES)),
               status=np.zeros(n, np.intc), bad_inputs=np.zeros(n, np.uintc), refused=np.zeros(n, np.intc))
    vehicle_array = vehicle_values(vehicle) if vehicle_array is None else vehicle_array
    assert lib.core_run(vehicle_array, settings_values(settings), n, times, inputs, out["forces"],
                        out["derivatives"], out["status"], out["bad_inputs"], out["refused"]) == 0
    assert not np.any(out["refused"] == -2), "a refused sample changed the C core"
    out["refused"] = (out["refused"] == -1).astype(np.intc)
    return out


def run_python(vehicle, settings, times, inputs) -> dict:
    estimator = ContactForceEstimator(vehicle, settings)
    update = estimator.update
    bit = {name: 1 << i for i, name in enumerate(INPUT_NAMES)}
    forces, derivatives, status, bad_inputs, refused = [], [], [], [], []
    for t, row in zip(np.asarray(times, float).tolist(), np.asarray(inputs, float).tolist()):
        try:
            update(t, row)
            refused.append(0)
        except ValueError:
            refused.append(1)
        forces.append(estimator.forces)
        derivatives.append(estimator.derivatives)
        status.append(estimator.status)
        bad_inputs.append(sum(bit[name] for name in estimator.bad_inputs) if estimator.bad_inputs else 0)
    n = len(refused)
    return dict(forces=np.array(forces, dtype=np.float64).reshape(n, N_FORCES),
                derivatives=np.array(derivatives, dtype=np.float64).reshape(n, N_DERIVATIVES),
                status=np.array(status, dtype=np.intc), bad_inputs=np.array(bad_inputs, dtype=np.uintc),
                refused=np.array(refused, dtype=np.intc))


def assert_identical(python: dict, c: dict, times, label: str) -> None:
    """Every output of every row bitwise equal; on failure, the first differing row in hex."""
    for key in ("forces", "derivatives", "status", "bad_inputs", "refused"):
        a, b = python[key], c[key]
        bits_a = a.view(np.uint64) if a.dtype == np.float64 else a
        bits_b = b.view(np.uint64) if b.dtype == np.float64 else b
        if not np.array_equal(bits_a, bits_b):
            rows = np.flatnonzero((bits_a != bits_b).reshape(len(times), -1).any(axis=1))
            k = rows[0]
            hexed = lambda v: [float(x).hex() for x in np.atleast_1d(v)] if a.dtype == np.float64 else v
            pytest.fail(f"{label}: {key} differs in {rows.size} rows, first row {k} (t = {times[k]!r}):\n"
                        f"  Python {hexed(a[k])}\n  C      {hexed(b[k])}")
    assert not np.any(~np.isfinite(python["forces"])), f"{label}: a non-finite force"


def check(lib, vehicle, settings, times, inputs, label: str) -> dict:
    python = run_python(vehicle, settings, times, inputs)
    assert_identical(python, run_c(lib, vehicle, settings, times, inputs), times, label)
    return python


# -- 1. the paper scenario with the validation's observer configurations -------------------------

@functools.lru_cache(maxsize=None)
def paper_signals(step: float) -> tuple[np.ndarray, np.ndarray]:
    from truck_plant.prescribed_forces import PaperScenario, generate
    frame = generate(PaperScenario(), step)
    return frame["time"].to_numpy(), frame[list(INPUT_NAMES)].to_numpy()


@functools.lru_cache(maxsize=None)
def paper_configurations() -> dict:
    from harness.paper_validation import load_configuration
    return {name: o["parameters"] for name, o in load_configuration()["observers"].items()}


def _paper_cases():
    names = list(paper_configurations())
    variants = {"base": {}, "n_substeps=4": {"n_substeps": 4}, "lateral_mode=1": {"lateral_mode": 1},
                "tau_eq=0.02": {"tau_eq": 0.02}}
    for step in (0.001, 0.005, 0.01):
        for name in names:
            for variant, override in variants.items():
                first_order = paper_configurations()[name].get("observer") == 1
                if variant == "tau_eq=0.02" and not first_order:
                    continue  # the super-twisting observers have no filter
                yield pytest.param(step, name, override, id=f"{step * 1e3:g}ms-{name}-{variant}")


@pytest.mark.parametrize("step, name, override", list(_paper_cases()))
def test_paper_scenario(core_lib, mining_truck, step, name, override):
    settings = ObserverSettings.from_values(**{**paper_configurations()[name], **override})
    times, inputs = paper_signals(step)
    python = check(core_lib, mining_truck, settings, times, inputs, f"paper {step} s {name} {override}")
    assert python["forces"][-1, 2] != 0.0  # the run went through the lateral reconstruction


# -- 2. the committed reference inputs of the estimator ------------------------------------------

@pytest.mark.parametrize("case_name", ["cross_check", "paper_scenario"])
def test_reference_inputs(core_lib, case_name):
    from fmu_build.reference_results import ReferenceCase
    from truck_contact_forces.interface import estimator_variables, parameters_from_fmu_values
    case = ReferenceCase("ContactForceEstimator", case_name)
    values = {v.name: v.start for v in estimator_variables() if v.causality == "parameter"}
    values.update(case.start_values)
    vehicle, settings = parameters_from_fmu_values(values)
    frame = case.inputs()
    times, inputs = frame["time"].to_numpy(), frame[list(INPUT_NAMES)].to_numpy()
    python = check(core_lib, vehicle, settings, times, inputs, f"reference {case_name}")
    # estimator_init resolves a negative (FMU: "at the axle CG") roll-centre height itself
    raw_h_rc = {name: float(values[name]) for name in ("h_rc_f", "h_rc_r") if float(values[name]) < 0.0}
    if not raw_h_rc:
        return
    raw = vehicle_values(vehicle, **raw_h_rc)
    assert_identical(python, run_c(core_lib, vehicle, settings, times, inputs, vehicle_array=raw), times,
                     f"reference {case_name}, h_rc = -1")


# -- 3. bad samples, standstill, steering beyond delta_max, repeated and backward times ----------

def bad_stream(seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """The paper signals at 5 ms (first 6 s) with every kind of bad sample and sample time."""
    rng = np.random.default_rng(seed)
    times, inputs = paper_signals(0.005)
    times, inputs = times[:1200].copy(), inputs[:1200].copy()
    limits = np.array(INPUT_LIMITS)
    i_delta, i_omega_f, i_omega_r = (INPUT_NAMES.index(n) for n in ("delta", "omega_f", "omega_r"))

    # non-finite and implausible values in random inputs at random rows; values at the limit are fine
    for k in rng.choice(np.arange(5, 1100), size=80, replace=False):
        for i in rng.choice(N_INPUTS, size=rng.integers(1, 4), replace=False):
            limit = limits[i]
            inputs[k, i] = rng.choice([math.nan, math.inf, -math.inf, limit * (1.0 + rng.random()), -2.0 * limit,
                                       np.nextafter(limit, math.inf), limit, -limit, -math.nan])
    inputs[3, i_omega_f] = math.nan  # a bad sample before the observers have seen three samples
    # steering beyond delta_max (1.0 by default, the input limit is 3.2) and exactly at it
    inputs[300:340, i_delta] = 1.2
    inputs[340:343, i_delta] = -1.0
    # standstill: wheel speeds about 0 (signed, exact zeros), then reversing (negative wheel speeds)
    inputs[500:560, i_omega_f] = rng.normal(0.0, 0.05, 60)
    inputs[500:560, i_omega_r] = rng.normal(0.0, 0.05, 60)
    inputs[520:523, [i_omega_f, i_omega_r]] = [[0.0, -0.0], [-0.0, 0.0], [-0.0, -0.0]]
    inputs[560:600, [i_omega_f, i_omega_r]] = -np.abs(inputs[560:600, [i_omega_f, i_omega_r]])
    # straight line (paper mode: below delta_min) and a subnormal steering angle (below the
    # smallest delta_min admitted, 1e-6 rad: the paper mode never divides by a subnormal sin)
    inputs[700:740, i_delta] = rng.choice([0.0, -0.0, 1e-4, -5e-4], 40)
    inputs[740:745, i_delta] = 5e-318
    # spring-force spikes inside the plausibility limit: single (an outlier of section 5.6) and two in a row
    i_spring = INPUT_NAMES.index("F_s_rl")
    inputs[800, i_spring] = 5e6
    inputs[850:852, i_spring] = -3e6

    rows_t, rows_u = [], []
    for k in range(times.size):
        t, u = times[k], inputs[k]
        if 1000 <= k < 1050:
            continue  # a gap: one long step
        rows_t.append(t)
        rows_u.append(u)
        if k % 37 == 11:   # the same time again, new values
            rows_t.append(t)
            rows_u.append(u * (1.0 + 1e-3 * rng.standard_normal(N_INPUTS)))
        if k % 53 == 7:    # the same time up to round-off, twice
            rows_t += [t + 1e-13, t - 5e-10]
            rows_u += [u * (1.0 + 1e-4 * rng.standard_normal(N_INPUTS)), u]
        if k % 61 == 5:    # before the last sample: refused, both cores unchanged
            rows_t += [t - 0.003, t - 2e-9]
            rows_u += [u * 1.1, u]
        if k % 71 == 3:    # just after the last sample (a tiny step), then the same time with a bad value
            bad = u.copy()
            bad[rng.integers(N_INPUTS)] = math.nan
            rows_t += [t + 3e-9, t + 3e-9]
            rows_u += [u, bad]
        if k % 89 == 17:   # a bad sample replaced by a good one at the same time
            bad = u.copy()
            bad[rng.integers(N_INPUTS)] = math.inf
            rows_t[-1:-1] = [t]
            rows_u[-1:-1] = [bad]
    # far later samples: huge steps (overflowing thresholds and gains), then refused and repeated
    last = rows_u[-1]
    rows_t += [1e6, 1e6 + 0.01, 1e300, 1e300, 5e299, 1.0000000000001e300]
    rows_u += [last, last, last, last * 0.9, last, last]
    return np.array(rows_t), np.array(rows_u)


BAD_STREAM_SETTINGS = {
    "defaults": dict(),  # observer 4: Kalman differentiator on the yaw rate, payload adaptation
    "kalman_no_hold_fixed_payload": dict(hold_max=0.0, payload_adaptation=False, q_r=1e3, noise_r=1e-5),
    "raw_spring_forces": dict(spring_tracking=False),
    "spring_tracking_extreme": dict(noise_F_s=1e-3, q_F_s_sum=1e6, q_F_s_gain=1e3, q_F_s_level=1e-15, q_F_s_rate=1e3),
    "no_yaw_model": dict(yaw_model=False),
    "yaw_model_extreme": dict(noise_yaw_model=1e-6, q_yaw_model_slip=1e6, q_yaw_model_a_y=1e-15, q_yaw_model_bias=1e6,
                              q_r=1e6),
    "no_wheel_model": dict(wheel_model=False),
    "wheel_model_extreme": dict(q_wheel_model=1e6, noise_T=1e-6, noise_omega=1e-6, hold_max=0.0,
                                q_wheel_model_bias=1e3),
    "no_lateral_filter": dict(lateral_filter=False),
    "no_wheel_moments": dict(wheel_moments=False),
    "lateral_filter_extreme": dict(q_lateral_filter=1e6, noise_a_y=1e-6),
    "lateral_filter_slow": dict(q_lateral_filter=1e-12, noise_a_y=10.0),
    "st_implicit": dict(observer=2),
    "st_explicit": dict(observer=2, discretisation=2),
    "st_known_implicit": dict(observer=3),
    "st_known_explicit": dict(observer=3, discretisation=2, n_substeps=2),
    "fo_implicit": dict(observer=1, K_r=0.1, K_wf=4.0, K_wr=12.0),
    "fo_explicit": dict(observer=1, discretisation=2, K_r=0.1, K_wf=4.0, K_wr=12.0),
    "fo_filter_substeps": dict(observer=1, K_r=0.5, K_wf=20.0, K_wr=20.0, tau_eq=0.05, n_substeps=3),
    "paper_mode": dict(lateral_mode=1, delta_min=1e-3),
    "paper_mode_smallest_delta_min": dict(lateral_mode=1, delta_min=1e-6, n_substeps=5),
    "no_lead_no_standstill": dict(lead_compensation=False, v_standstill=0.0, delta_max=0.5),
}


@pytest.mark.parametrize("name", list(BAD_STREAM_SETTINGS))
def test_bad_samples(core_lib, mining_truck, name):
    settings = ObserverSettings.from_values(**BAD_STREAM_SETTINGS[name])
    times, inputs = bad_stream()
    python = check(core_lib, mining_truck, settings, times, inputs, f"bad stream {name}")
    # the stream exercised what it is for
    status = python["status"]
    assert python["refused"].sum() >= 30
    assert np.any(status & 1) and np.any(status & 2) and np.any(status & 16)
    if name == "paper_mode_smallest_delta_min":  # a subnormal steering angle is a straight line
        rows = inputs[:, INPUT_NAMES.index("delta")] == 5e-318
        assert np.all(python["status"][rows] & 8)
    if settings.limits.v_standstill > 0.0:
        assert np.any(status & 4)
    if settings.lateral_mode == 1:
        assert np.any(status & 8)


def test_has_sample_at(core_lib, mining_truck):
    """The same-time tolerance 1e-9 + 1e-12 |t|, at its edges."""
    settings = ObserverSettings()
    sample = np.ascontiguousarray(paper_signals(0.01)[1][5])
    for t_sample in (0.0, 1.0, 123.456, 1e6, 1e9):
        tolerance = 1e-9 + 1e-12 * abs(t_sample)
        candidates = [t_sample, t_sample + 1e-13, t_sample - 1e-13, t_sample + tolerance, t_sample - tolerance,
                      np.nextafter(t_sample + tolerance, math.inf), np.nextafter(t_sample - tolerance, -math.inf),
                      t_sample + 2 * tolerance, math.nan, math.inf]
        for t in candidates:
            estimator = ContactForceEstimator(mining_truck, settings)
            estimator.update(t_sample, sample.tolist())
            expected = estimator.has_sample_at(float(t))
            assert core_lib.core_has_sample_at(vehicle_values(mining_truck), settings_values(settings), t_sample,
                                               sample, float(t)) == int(expected), (t_sample, t)


def test_non_finite_times(core_lib, mining_truck):
    """A NaN or infinite sample time is accepted by both cores alike (see estimator.py: no check)."""
    times, inputs = paper_signals(0.01)
    times, inputs = times[:60].copy(), inputs[:60].copy()
    times[20] = math.nan
    times[40] = math.inf
    check(core_lib, mining_truck, ObserverSettings(), times, inputs, "non-finite times")


# -- 4. random settings on a noisy signal --------------------------------------------------------

def random_settings(rng) -> ObserverSettings:
    log_uniform = lambda lo, hi: float(10.0 ** rng.uniform(math.log10(lo), math.log10(hi)))
    values = dict(
        observer=int(rng.integers(1, 5)), lateral_mode=int(rng.integers(1, 3)), discretisation=int(rng.integers(1, 3)),
        lead_compensation=bool(rng.integers(0, 2)), n_substeps=int(rng.choice([1, 1, 1, 2, 3, 4, 7])),
        K_r=log_uniform(1e-3, 1e3), K_wf=log_uniform(1e-2, 1e5), K_wr=log_uniform(1e-2, 1e5),
        tau_eq=0.0 if rng.random() < 0.4 else log_uniform(1e-4, 10.0),
        alpha_r=log_uniform(1e-2, 1e6), alpha_wf=log_uniform(1e-1, 1e8), alpha_wr=log_uniform(1e-1, 1e8),
        lambda_r=log_uniform(1e-2, 1e4), lambda_wf=log_uniform(1e-1, 1e4), lambda_wr=log_uniform(1e-1, 1e4),
        delta_min=float(rng.uniform(1e-6, 0.03)), delta_max=float(rng.uniform(0.015, 1.4)),
        v_standstill=float(rng.choice([0.0, rng.uniform(0.0, 10.0)])),
        L_r=log_uniform(1e-3, 1e4), L_wf=log_uniform(1e-3, 1e6), L_wr=log_uniform(1e-3, 1e6),
        q_r=log_uniform(1e-6, 1e6), noise_r=log_uniform(1e-6, 1.0), hold_max=float(rng.choice([0.0, 0.02, 0.1, 10.0])),
        payload_adaptation=bool(rng.integers(0, 2)), payload_time_constant=log_uniform(0.01, 100.0),
        payload_a_x_max=log_uniform(1e-3, 10.0), spring_tracking=bool(rng.random() < 0.8),
        noise_F_s=log_uniform(1e-3, 1e6), q_F_s_sum=log_uniform(1e-12, 1e6), q_F_s_gain=log_uniform(1e-15, 1e3),
        q_F_s_level=log_uniform(1e-15, 1e3), q_F_s_rate=log_uniform(1e-15, 1e3), yaw_model=bool(rng.random() < 0.8),
        noise_yaw_model=log_uniform(1e-6, 1e3), q_yaw_model_slip=log_uniform(1e-15, 1e6),
        q_yaw_model_a_y=log_uniform(1e-15, 1e6), q_yaw_model_bias=log_uniform(1e-15, 1e6),
        wheel_model=bool(rng.random() < 0.8), q_wheel_model=log_uniform(1e-12, 1e6), noise_T=log_uniform(1e-6, 1e6),
        noise_omega=log_uniform(1e-6, 1.0), q_wheel_model_bias=log_uniform(1e-15, 1e3),
        lateral_filter=bool(rng.random() < 0.8), q_lateral_filter=log_uniform(1e-12, 1e6),
        noise_a_y=log_uniform(1e-6, 10.0), wheel_moments=bool(rng.random() < 0.8))
    for gain in ("alpha_r", "alpha_wf", "alpha_wr", "lambda_r", "lambda_wf", "lambda_wr"):
        if rng.random() < 0.3:
            values[gain] = 0.0  # derived from L by Levant's rule
    return ObserverSettings.from_values(**values)  # checks every range


@functools.lru_cache(maxsize=None)
def noisy_signal(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """2000 rows of the paper signals at 5 ms with seeded sensor noise (report-like)."""
    rng = np.random.default_rng(seed)
    times, inputs = paper_signals(0.005)
    times, inputs = times[:2000], inputs[:2000].copy()
    scale = np.array([1e-4, 50.0, 50.0, 2e-4, 2e-3, 2e-3, 0.05, 0.05, 300.0, 300.0, 300.0, 300.0, 0.3, 0.3,
                      0.2, 0.2])
    inputs += scale * rng.standard_normal(inputs.shape)
    return times, inputs


@pytest.mark.parametrize("seed", range(30))
def test_random_settings(core_lib, mining_truck, road_truck, seed):
    rng = np.random.default_rng(1000 + seed)
    settings = random_settings(rng)
    vehicle = mining_truck if seed % 2 == 0 else road_truck
    log_uniform = lambda lo, hi: float(10.0 ** rng.uniform(math.log10(lo), math.log10(hi)))
    vehicle = dataclasses.replace(vehicle, tyre_slip_stiffness_f=log_uniform(0.5, 100.0),
                                  tyre_slip_stiffness_r=log_uniform(0.5, 100.0),
                                  tyre_relaxation_length_f=log_uniform(0.01, 10.0),
                                  tyre_relaxation_length_r=log_uniform(0.01, 10.0),
                                  body_roll_frequency=0.0 if rng.random() < 0.2 else log_uniform(0.1, 10.0),
                                  spring_frequency_f=0.0 if rng.random() < 0.2 else log_uniform(0.1, 10.0),
                                  spring_frequency_r=log_uniform(0.1, 10.0), roll_lever=rng.uniform(0.0, 5.0),
                                  I_y_s=0.0 if rng.random() < 0.2 else log_uniform(1e2, 1e8),
                                  payload_roll_lever=rng.uniform(0.0, 10.0),
                                  twin_spacing_r=0.0 if rng.random() < 0.2 else rng.uniform(0.0, 2.0))
    times, inputs = noisy_signal(seed % 3)
    check(core_lib, vehicle, settings, times, inputs, f"random settings {seed}: {settings}")


@pytest.mark.parametrize("frequency", [0.0, 0.05, 10.0])
def test_body_roll_frequency_edges(core_lib, road_truck, frequency):
    """The spring tracking's roll mode off, very slow and at the parameter's maximum, without dampers too."""
    times, inputs = noisy_signal(1)
    for damper in (road_truck.damper_time_constant_f, 0.0):
        vehicle = dataclasses.replace(road_truck, body_roll_frequency=frequency, damper_time_constant_f=damper,
                                      damper_time_constant_r=damper)
        check(core_lib, vehicle, ObserverSettings(), times, inputs, f"body_roll_frequency {frequency}, tau {damper}")


@pytest.mark.parametrize("frequency", [0.0, 0.05, 10.0])
def test_spring_frequency_edges(core_lib, road_truck, frequency):
    """The suspension's heave and roll modes off, very slow and at the parameter's maximum, with and without the
    body's roll mode (which the roll modes share)."""
    times, inputs = noisy_signal(2)
    for roll_frequency in (road_truck.body_roll_frequency, 0.0):
        vehicle = dataclasses.replace(road_truck, spring_frequency_f=frequency, spring_frequency_r=frequency,
                                      body_roll_frequency=roll_frequency)
        check(core_lib, vehicle, ObserverSettings(), times, inputs,
              f"spring_frequency {frequency}, body_roll_frequency {roll_frequency}")


@pytest.mark.parametrize("pitch_inertia", [0.0, 1.0, 1e8])
def test_pitch_inertia_edges(core_lib, road_truck, pitch_inertia):
    """The body's pitch left out, a body with next to no pitch inertia (the axles' heave modes stiff and strongly
    coupled) and the parameter's maximum, with the payload adaptation on and off."""
    times, inputs = noisy_signal(0)
    for adaptation in (True, False):
        check(core_lib, dataclasses.replace(road_truck, I_y_s=pitch_inertia),
              ObserverSettings.from_values(payload_adaptation=adaptation), times, inputs,
              f"I_y_s {pitch_inertia}, payload_adaptation {adaptation}")


@pytest.mark.parametrize("case", ["laden", "lever_beyond_the_margin", "no_spring_frequency", "tiny_frequency"])
def test_roll_frequency_follows_the_payload_edges(core_lib, road_truck, case):
    """The body's roll frequency at the weighed payload (section 5.5): a payload weighed far from the parameters'
    (the springs 1.8 times their static load), a roll lever whose gravity moment exceeds the roll stiffness at the
    parameters (f0 kept), no spring stiffness (f0 kept) and a very slow roll mode."""
    times, inputs = noisy_signal(1)
    springs = [INPUT_NAMES.index(name) for name in ("F_s_fl", "F_s_fr", "F_s_rl", "F_s_rr")]
    inputs = inputs.copy()
    inputs[:, springs] *= 1.8
    vehicle = {"laden": road_truck,
               "lever_beyond_the_margin": dataclasses.replace(road_truck, roll_lever=5.0, payload_roll_lever=0.5,
                                                              spring_frequency_f=0.3, spring_frequency_r=0.3),
               "no_spring_frequency": dataclasses.replace(road_truck, spring_frequency_f=0.0, spring_frequency_r=0.0),
               "tiny_frequency": dataclasses.replace(road_truck, body_roll_frequency=1e-3)}[case]
    check(core_lib, vehicle, ObserverSettings.from_values(payload_time_constant=0.5), times, inputs, f"roll frequency {case}")


# -- the win64 build -----------------------------------------------------------------------------

def test_core_compiles_for_win64(tmp_path):
    compiler = shutil.which("x86_64-w64-mingw32-gcc")
    if compiler is None:
        pytest.skip("x86_64-w64-mingw32-gcc not installed: the win64 build of the core is not checked")
    write_generated(tmp_path)
    command = [compiler, *CFLAGS, f"-I{tmp_path}", f"-I{NATIVE}", "-c", str(CORE_C), "-o",
               str(tmp_path / "estimator_core.obj")]
    result = subprocess.run(command, capture_output=True, text=True)
    assert result.returncode == 0, f"{' '.join(command)}\n{result.stdout}{result.stderr}"
    assert (tmp_path / "estimator_core.obj").stat().st_size > 0
