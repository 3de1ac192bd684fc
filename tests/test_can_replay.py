"""Round trip through CAN logs: a drive written by can-log and replayed gives the co-simulation's forces.

One co-simulation (plant and estimator FMUs, realistic sensors, 3 s of the step steer) is the
reference; its plant rows are written as a log in every format and with every fault, each log
replayed through the real estimator FMU. Without faults the forces are the co-simulation's
exactly: the plant delivers its signals on the DBC's grid through the same mapping, so the
frames lose nothing (the quantisation is already in the reference). Faults change the forces
from the first affected frame on, and gaps are flagged.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fmu_build.can_database import write_can_database
from harness.can_frames import CanLogError, TruckMessages, load_dbc
from harness.can_log import LogFaults, drive_frames, write_frames
from harness.can_replay import ReplayGapError, replay_log
from harness.configurations import load_observers
from harness.cosim import estimates_of, run_cosimulation
from harness.scenario import load_manoeuvre
from truck_contract.signals import FORCE_NAMES
from truck_plant.can_mapping import load_can_mapping

ROOT = Path(__file__).resolve().parents[1]

VEHICLE, STEP, DURATION = "road_truck_18t", 0.01, 3.0
OBSERVER = load_observers()["fmu_defaults"]["parameters"]


@pytest.fixture(scope="module")
def dbc(tmp_path_factory):
    return write_can_database(tmp_path_factory.mktemp("dbc"))


@pytest.fixture(scope="module")
def drive(plant_fmu, estimator_fmu):
    """The reference: plant and estimator FMUs co-simulated, the plant rows and the estimates."""
    manoeuvre = dataclasses.replace(load_manoeuvre("step_steer", VEHICLE), duration=DURATION)
    return run_cosimulation(plant_fmu, estimator_fmu, manoeuvre, {"st": OBSERVER}, step=STEP)


@pytest.fixture(scope="module")
def messages(dbc):
    return TruckMessages(load_dbc(dbc), load_can_mapping(VEHICLE), dbc)


def write_log(drive, messages, path, faults=LogFaults()):
    return write_frames(drive_frames(drive, messages, load_can_mapping(VEHICLE), STEP, faults), path)


def replayed(path, dbc, fmu, out, **options):
    summary = replay_log(path, dbc, VEHICLE, fmu, out, STEP, observer=OBSERVER, quiet=True, **options)
    return pd.read_parquet(out / "forces.parquet"), summary


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".mf4", ".log"])
def test_round_trip_gives_the_cosimulation_forces(suffix, drive, messages, dbc, estimator_fmu, tmp_path):
    log = tmp_path / f"drive{suffix}"
    count = write_log(drive, messages, log)
    forces, summary = replayed(log, dbc, estimator_fmu, tmp_path / "out")
    reference = estimates_of(drive, "st")
    assert summary["frames"] == count and summary["frames_ignored"] == 0 and summary["steps_flagged_gap"] == 0
    assert len(forces) == len(reference)
    np.testing.assert_array_equal(forces["time"], reference["time"])
    for name in FORCE_NAMES:  # exact: the frames carry the plant's values without loss
        np.testing.assert_array_equal(forces[name], reference[name], err_msg=name)
    np.testing.assert_array_equal(forces["estimator_status"], reference["estimator_status"])
    rates = {name: m["rate_hz"] for name, m in summary["messages"].items()}
    assert rates == pytest.approx({"VDC2": 100, "EBC1": 100, "EEC1": 100, "HRW": 50, "ASC4": 10, "AXACC": 1000},
                                  rel=1e-3)


def test_native_estimator_replays_the_same_forces(drive, messages, dbc, native_fmu, tmp_path):
    log = tmp_path / "drive.blf"
    write_log(drive, messages, log)
    forces, _ = replayed(log, dbc, native_fmu, tmp_path / "out")
    reference = estimates_of(drive, "st")
    for name in FORCE_NAMES:
        np.testing.assert_array_equal(forces[name], reference[name], err_msg=name)


def test_a_dbc_without_the_torque_fraction_replays_with_the_whole_percent(drive, messages, dbc, estimator_fmu,
                                                                          tmp_path):
    """An older engine's DBC has no SPN 4154: the replay takes SPN 513 alone, so only F_x_r moves,
    by less than one percent of the rear reference torque over the rolling radius."""
    log = tmp_path / "drive.blf"
    write_log(drive, messages, log)
    older = tmp_path / "older.dbc"
    older.write_text("\n".join(line for line in dbc.read_text().splitlines()
                               if "ActualEnginePercentTorqueHighResolution" not in line))
    forces, _ = replayed(log, older, estimator_fmu, tmp_path / "out")
    reference = estimates_of(drive, "st")
    step = 0.01 * 2100.0 * 3.4 / 0.51  # N: 1 % of the road truck's 7140 N.m at r_w_r
    difference = np.abs(forces["F_x_r"].to_numpy() - reference["F_x_r"].to_numpy())
    assert 0.0 < difference.max() <= step * (1.0 + 1e-9)
    for name in set(FORCE_NAMES) - {"F_x_r"}:
        np.testing.assert_array_equal(forces[name], reference[name], err_msg=name)


def first_difference(forces, reference) -> float:
    """Time [s] of the first step whose forces differ from the reference (inf if none)."""
    differs = np.zeros(len(reference), dtype=bool)
    for name in FORCE_NAMES:
        a, b = forces[name].to_numpy(), reference[name].to_numpy()
        differs |= ~((a == b) | (np.isnan(a) & np.isnan(b)))
    return float(reference["time"][differs].iloc[0]) if differs.any() else np.inf


def test_dropped_frames(drive, messages, dbc, estimator_fmu, tmp_path):
    log = tmp_path / "dropped.blf"
    count = write_log(drive, messages, log, LogFaults(drop_rate=0.05, seed=3))
    forces, summary = replayed(log, dbc, estimator_fmu, tmp_path / "out")
    complete = sum(int(DURATION / m.period + 1e-6) + 1 for m in messages.messages.values())
    assert summary["frames"] == count and 0.93 * complete < count < 0.97 * complete
    assert sum(m["frames"] for m in summary["messages"].values()) == count
    assert summary["steps_flagged_gap"] == 0 and np.isfinite(forces[list(FORCE_NAMES)].to_numpy()).all()
    # held values stand in for a lost frame: the forces leave the reference, not before the first loss
    assert 0.0 < first_difference(forces, estimates_of(drive, "st")) < DURATION


def test_jitter_within_the_stamp_tolerance_changes_nothing(drive, messages, dbc, estimator_fmu, tmp_path):
    log = tmp_path / "jitter.asc"
    write_log(drive, messages, log, LogFaults(jitter=5e-5, seed=1))
    forces, _ = replayed(log, dbc, estimator_fmu, tmp_path / "out")
    assert first_difference(forces, estimates_of(drive, "st")) == np.inf


def test_jitter_delays_frames_to_the_next_step(drive, messages, dbc, estimator_fmu, tmp_path):
    log = tmp_path / "jitter.blf"
    count = write_log(drive, messages, log, LogFaults(jitter=0.003, seed=1))
    forces, summary = replayed(log, dbc, estimator_fmu, tmp_path / "out")
    assert summary["frames"] == count and summary["steps_flagged_gap"] == 0
    assert first_difference(forces, estimates_of(drive, "st")) < DURATION


def test_a_message_that_stops_is_flagged_not_invented(drive, messages, dbc, estimator_fmu, tmp_path):
    log = tmp_path / "stop.mf4"
    write_log(drive, messages, log, LogFaults(stop=("EBC1", 2.0)))
    out = tmp_path / "out"
    with pytest.raises(ReplayGapError, match=r"1 gap\(s\) longer than --max-gap 0.5 s \(EBC1 1.99-3.00 s\)"):
        replay_log(log, dbc, VEHICLE, estimator_fmu, out, STEP, max_gap=0.5, observer=OBSERVER, quiet=True)
    forces = pd.read_parquet(out / "forces.parquet")
    reference = estimates_of(drive, "st")
    assert first_difference(forces, reference) >= 1.99       # identical while EBC1 was received
    late = forces["time"] > 1.99 + 0.5 + 1e-9
    assert (forces["gap"] == late.astype(int)).all()
    assert forces.loc[late, list(FORCE_NAMES)].isna().all().all()
    assert (forces.loc[late, "estimator_status"] & 1).all()  # the FMU was given NaN for T_f and T_r
    summary = json.loads((out / "summary.json").read_text())
    assert summary["messages"]["EBC1"]["gaps_s"] == [[pytest.approx(1.99), pytest.approx(3.0)]]
    assert pd.read_csv(out / "forces.csv")["gap"].sum() == late.sum()


def test_bus_off_within_the_limit_holds_beyond_it_is_flagged(drive, messages, dbc, estimator_fmu, tmp_path):
    log = tmp_path / "bus_off.log"
    write_log(drive, messages, log, LogFaults(bus_off=(1.5, 0.3)))
    forces, summary = replayed(log, dbc, estimator_fmu, tmp_path / "held", max_gap=0.5)
    assert summary["steps_flagged_gap"] == 0 and 1.5 <= first_difference(forces, estimates_of(drive, "st")) < 2.0
    assert summary["messages"]["ASC4"]["longest_silence_s"] == pytest.approx(0.4, abs=1e-5)
    with pytest.raises(ReplayGapError, match="gap"):
        replay_log(log, dbc, VEHICLE, estimator_fmu, tmp_path / "flagged", STEP, max_gap=0.2, observer=OBSERVER,
                   quiet=True)
    flagged = pd.read_parquet(tmp_path / "flagged" / "forces.parquet")
    gap_times = flagged.loc[flagged["gap"] == 1, "time"]
    # ASC4's last frame before the bus-off is at 1.4 s: older than 0.2 s from 1.6 s on; all back at 1.8 s
    assert gap_times.min() == pytest.approx(1.61) and gap_times.max() == pytest.approx(1.79)


def test_bad_logs_and_databases_are_one_line_errors(drive, messages, dbc, estimator_fmu, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    for suffix in (".blf", ".mf4", ".log"):
        bad = tmp_path / f"text{suffix}"
        bad.write_text("not a log\n")
        with pytest.raises(CanLogError, match=f"{bad} is not a (readable )?(BLF|MF4|candump) log"):
            replay_log(bad, dbc, VEHICLE, estimator_fmu, out, STEP, quiet=True)
        assert not list(out.glob("forces.*"))  # nothing half-written
    lacking = tmp_path / "lacking.dbc"
    lacking.write_text("\n".join(line for line in dbc.read_text().splitlines() if "ASC4" not in line))
    log = tmp_path / "drive.log"
    write_log(drive, messages, log)
    with pytest.raises(CanLogError, match="has no message ASC4, which the estimator inputs F_s_fl, F_s_fr, F_s_rl"):
        replay_log(log, lacking, VEHICLE, estimator_fmu, out, STEP, quiet=True)
    never = tmp_path / "never.log"
    write_log(drive, messages, never, LogFaults(stop=("HRW", 0.0)))
    with pytest.raises(CanLogError, match="the messages HRW never appear"):
        replay_log(never, dbc, VEHICLE, estimator_fmu, out, STEP, quiet=True)
    lines = log.read_text().splitlines()
    backwards = tmp_path / "backwards.log"
    stamp = lines[0][1:lines[0].index(")")]
    earlier = lines[0].replace(stamp, f"{float(stamp) - 1.0:.6f}")  # a frame a second before the first
    backwards.write_text("\n".join(lines[:20] + [earlier] + lines[20:]) + "\n")
    with pytest.raises(CanLogError, match="timestamps go backwards at frame 21"):
        replay_log(backwards, dbc, VEHICLE, estimator_fmu, out, STEP, quiet=True)


def test_unknown_identifiers_and_other_source_addresses_are_ignored(drive, messages, dbc, estimator_fmu, tmp_path):
    log = tmp_path / "drive.blf"
    frames = list(drive_frames(drive, messages, load_can_mapping(VEHICLE), STEP, LogFaults()))
    foreign = [(t, 0x18FEF100 | 0x17, bytes(8)) for t, _, _ in frames[::50]]  # CCVS from another ECU
    foreign += [(t, messages.messages["VDC2"].identifier & ~0xFF | 0x33, bytes(8)) for t, _, _ in frames[::70]]
    merged = sorted(frames + foreign, key=lambda f: f[0])
    write_frames(iter(merged), log)
    forces, summary = replayed(log, dbc, estimator_fmu, tmp_path / "out")
    assert summary["frames_ignored"] == len(foreign) and "0x18FEF117" in summary["unknown_identifiers"]
    reference = estimates_of(drive, "st")
    for name in FORCE_NAMES:
        np.testing.assert_array_equal(forces[name], reference[name], err_msg=name)


def test_the_commands_end_to_end(plant_fmu, estimator_fmu, dbc, tmp_path):
    """can-log then replay from the command line: exit status 0, the files; a gap is one line and status 1."""
    env_path = f"{ROOT}:{ROOT / 'fmu_src'}"
    run = lambda *args: subprocess.run([sys.executable, "-m", "harness", *args], cwd=ROOT, capture_output=True,
                                       text=True, env={**os.environ, "PYTHONPATH": env_path})
    log = tmp_path / "drive.mf4"
    done = run("can-log", "--scenario", "step_steer", "--vehicle", VEHICLE, "--out", str(log), "--duration", "1",
               "--plant", str(plant_fmu), "--dbc", str(dbc), "--stop", "ASC4@0.3", "--truth", str(tmp_path / "t.parquet"))
    assert done.returncode == 0, done.stderr
    truth = pd.read_parquet(tmp_path / "t.parquet")
    assert {f"{n}_true" for n in FORCE_NAMES} <= set(truth.columns) and truth["time"].iloc[-1] == pytest.approx(1.0)
    done = run("replay", str(log), "--dbc", str(dbc), "--vehicle", VEHICLE, "--out", str(tmp_path / "out"),
               "--fmu", str(estimator_fmu), "--max-gap", "0.45", "--truth", str(tmp_path / "t.parquet"))
    assert done.returncode == 1 and done.stderr.count("\n") == 1, done.stderr
    assert "gap(s) longer than --max-gap 0.45 s (ASC4 0.20-1.00 s)" in done.stderr
    for name in ("forces.csv", "forces.parquet", "forces.mf4", "forces.png", "forces_vs_truth_longitudinal.png",
                 "forces_vs_truth_lateral.png", "forces_vs_truth_vertical.png", "summary.md", "summary.json"):
        assert (tmp_path / "out" / name).is_file(), name
    from asammdf import MDF
    with MDF(tmp_path / "out" / "forces.mf4") as mdf:
        assert mdf.get("F_y_f").unit == "N" and len(mdf.get("F_y_f").samples) == 101
    assert pd.read_csv(tmp_path / "out" / "forces.csv").columns[1] == "F_x_f [N]"
    done = run("replay", str(tmp_path / "t.parquet"), "--vehicle", VEHICLE, "--out", str(tmp_path / "out"))
    assert done.returncode == 2 and "not a CAN log extension ('.parquet')" in done.stderr
    done = run("replay", str(log), "--dbc", str(dbc), "--vehicle", VEHICLE, "--out", str(tmp_path / "out"),
               "--fmu", str(estimator_fmu), "--truth", str(log))
    assert done.returncode == 1 and done.stderr.startswith("python -m harness replay: error: cannot read the truth")


def test_braking_mining_truck_round_trip(plant_fmu, estimator_fmu, dbc, tmp_path):
    """Braking: T_r is the engine's torque (EEC1) minus the pedal's rear brake torque (EBC1), both exact."""
    vehicle = "mining_truck_76t"
    manoeuvre = dataclasses.replace(load_manoeuvre("accelerate_brake_in_curve", vehicle), duration=8.0)
    drive = run_cosimulation(plant_fmu, estimator_fmu, manoeuvre, {"st": OBSERVER}, step=STEP)
    assert drive["T_r"].min() < -1e4 and drive["T_f"].min() < -1e4  # the brakes are on after 7 s
    mapping = load_can_mapping(vehicle)
    log = tmp_path / "braking.log"
    write_frames(drive_frames(drive, TruckMessages(load_dbc(dbc), mapping, dbc), mapping, STEP, LogFaults()), log)
    replay_log(log, dbc, vehicle, estimator_fmu, tmp_path / "out", STEP, observer=OBSERVER, quiet=True)
    forces, reference = pd.read_parquet(tmp_path / "out" / "forces.parquet"), estimates_of(drive, "st")
    for name in FORCE_NAMES:
        np.testing.assert_array_equal(forces[name], reference[name], err_msg=name)


def test_can_log_refuses_a_stop_of_a_message_it_does_not_send(plant_fmu, dbc, tmp_path, capsys):
    from harness.__main__ import main
    log = tmp_path / "never_written.blf"
    code = main(["can-log", "--scenario", "step_steer", "--out", str(log), "--plant", str(plant_fmu), "--dbc",
                 str(dbc), "--stop", "CCVS@1"])
    error = capsys.readouterr().err
    assert code == 1 and error.count("\n") == 1 and "--stop names the message CCVS" in error
    assert not log.exists()  # refused before the plant ran


def test_a_users_mapping_file_and_its_source_addresses(drive, messages, dbc, estimator_fmu, tmp_path):
    """--vehicle takes a mapping file; a source address the bus does not use is named with the one it does."""
    from truck_plant.can_mapping import CAN_MAPPING_DIR
    log = tmp_path / "drive.blf"
    write_log(drive, messages, log)
    text = (CAN_MAPPING_DIR / f"{VEHICLE}.toml").read_text()
    mine = tmp_path / "my_truck.toml"
    mine.write_text(text)
    summary = replay_log(log, dbc, str(mine), estimator_fmu, tmp_path / "out", STEP, observer=OBSERVER, quiet=True)
    forces, reference = pd.read_parquet(tmp_path / "out" / "forces.parquet"), estimates_of(drive, "st")
    np.testing.assert_array_equal(forces["F_y_f"], reference["F_y_f"])
    assert summary["vehicle"] == str(mine)
    mine.write_text(text.replace("EEC1  = 0x00", "EEC1  = 0x01"))
    with pytest.raises(CanLogError, match="EEC1 never appear.*EEC1 came only from source address\\(es\\) 0x00"):
        replay_log(log, dbc, str(mine), estimator_fmu, tmp_path / "out", STEP, quiet=True)
