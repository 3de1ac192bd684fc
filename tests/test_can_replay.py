"""Round trip through CAN logs: a drive written by can-log and replayed gives the co-simulation's forces.

One co-simulation (plant and estimator FMUs, realistic sensors, 3 s of the step steer) is the
reference; its plant rows are written as a log in every format and with every fault, each log
replayed through the real estimator FMU. Without faults the forces are the co-simulation's
exactly: the plant delivers its signals on the DBC's grid through the same mapping, so the
frames lose nothing (the quantisation is already in the reference). Faults change the forces
from the first affected frame on, and gaps are flagged.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import subprocess
import sys
import time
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
    """An older engine's DBC has no SPN 4154: the replay takes SPN 513 alone, so only F_x_r moves, by less
    than one percent of the rear reference torque over the rolling radius, through the wheel filter (section
    4.7), which takes the torque as its known input and answers a step of it with an overshoot to 1.39 times
    the step's T / r_w 40 ms on (the road truck's step steer, cores): at most 1.5 times that."""
    log = tmp_path / "drive.blf"
    write_log(drive, messages, log)
    older = tmp_path / "older.dbc"
    older.write_text("\n".join(line for line in dbc.read_text().splitlines()
                               if "ActualEnginePercentTorqueHighResolution" not in line))
    forces, _ = replayed(log, older, estimator_fmu, tmp_path / "out")
    reference = estimates_of(drive, "st")
    step = 0.01 * 2100.0 * 3.4 / 0.51  # N: 1 % of the road truck's 7140 N.m at r_w_r
    difference = np.abs(forces["F_x_r"].to_numpy() - reference["F_x_r"].to_numpy())
    assert 0.0 < difference.max() <= 1.5 * step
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


def test_bus_off_within_the_limit_holds_beyond_it_is_a_jump(drive, messages, dbc, estimator_fmu, tmp_path):
    log = tmp_path / "bus_off.log"
    write_log(drive, messages, log, LogFaults(bus_off=(1.5, 0.3)))
    forces, summary = replayed(log, dbc, estimator_fmu, tmp_path / "held", max_gap=0.5)
    assert summary["steps_flagged_gap"] == 0 and 1.5 <= first_difference(forces, estimates_of(drive, "st")) < 2.0
    assert summary["messages"]["ASC4"]["longest_silence_s"] == pytest.approx(0.4, abs=1e-5)
    assert summary["jumps_s"] == []
    # with a limit of 0.2 s the silent bus (no frame from AXACC's at 1.499 s to 1.8 s) is a jump: no rows in it
    with pytest.raises(ReplayGapError, match=r"1 jump\(s\) of the log's time longer than --max-gap \(1.50-1.80 s\)"):
        replay_log(log, dbc, VEHICLE, estimator_fmu, tmp_path / "flagged", STEP, max_gap=0.2, observer=OBSERVER,
                   quiet=True)
    flagged = pd.read_parquet(tmp_path / "flagged" / "forces.parquet")
    times = flagged["time"].to_numpy()
    assert np.diff(times).max() == pytest.approx(0.31) and times[np.diff(times).argmax()] == pytest.approx(1.49)
    assert len(flagged) == len(forces) - 30 and (flagged["gap"] == 0).all()
    summary = json.loads((tmp_path / "flagged" / "summary.json").read_text())
    assert summary["jumps_s"] == [[pytest.approx(1.499), pytest.approx(1.8)]]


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
    with pytest.raises(ReplayGapError, match="damaged: timestamps go backwards at frame 21: -1.000000 s after "
                                             "0.011000 s: skipped"):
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


def harness(*args, timeout=300):
    """`python -m harness ARGS` of this checkout."""
    return subprocess.run([sys.executable, "-m", "harness", *args], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'fmu_src'}"}, timeout=timeout)


def test_the_commands_end_to_end(plant_fmu, estimator_fmu, dbc, tmp_path):
    """can-log then replay from the command line: exit status 0, the files; a gap is one line and status 1,
    the closing line naming every file written."""
    run = harness
    log = tmp_path / "drive.mf4"
    done = run("can-log", "--scenario", "step_steer", "--vehicle", VEHICLE, "--out", str(log), "--duration", "1",
               "--plant", str(plant_fmu), "--dbc", str(dbc), "--stop", "ASC4@0.3", "--truth", str(tmp_path / "t.parquet"))
    assert done.returncode == 0, done.stderr
    truth = pd.read_parquet(tmp_path / "t.parquet")
    assert {f"{n}_true" for n in FORCE_NAMES} <= set(truth.columns) and truth["time"].iloc[-1] == pytest.approx(1.0)
    done = run("replay", str(log), "--dbc", str(dbc), "--vehicle", VEHICLE, "--out", str(tmp_path / "out"),
               "--fmu", str(estimator_fmu), "--max-gap", "0.45", "--truth", str(tmp_path / "t.parquet"))
    assert done.returncode == 1 and done.stderr.count("\n") == 1, done.stderr
    assert done.stderr.startswith("python -m harness replay: warning: ")
    assert "gap(s) longer than --max-gap 0.45 s (ASC4 0.20-1.00 s)" in done.stderr
    written = sorted(path.name for path in (tmp_path / "out").iterdir())
    assert written == sorted(("forces.csv", "forces.parquet", "forces.mf4", "forces.png",
                              "forces_vs_truth_longitudinal.png", "forces_vs_truth_lateral.png",
                              "forces_vs_truth_vertical.png", "summary.md", "summary.json"))
    assert done.stdout.startswith(f"replayed {log}: ") and done.stdout.count("\n") == 1
    assert sorted(done.stdout.strip().split(f"wrote in {tmp_path / 'out'}: ")[1].split(", ")) == written
    from asammdf import MDF
    with MDF(tmp_path / "out" / "forces.mf4") as mdf:
        assert mdf.get("F_y_f").unit == "N" and len(mdf.get("F_y_f").samples) == 101
    assert pd.read_csv(tmp_path / "out" / "forces.csv").columns[1] == "F_x_f [N]"
    done = run("replay", str(tmp_path / "t.parquet"), "--vehicle", VEHICLE, "--out", str(tmp_path / "out"))
    assert done.returncode == 2 and "not a CAN log extension ('.parquet')" in done.stderr
    done = run("replay", str(log), "--dbc", str(dbc), "--vehicle", VEHICLE, "--out", str(tmp_path / "out"),
               "--fmu", str(estimator_fmu), "--truth", str(log))
    assert done.returncode == 2 and done.stderr.startswith("python -m harness replay: error: cannot read the truth")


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
    assert code == 2 and error.count("\n") == 1 and "--stop names the message CCVS" in error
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


# Damaged logs, long jumps, outputs and exit statuses (docs/replay.md, "A damaged log")

def candump_lines(drive, messages, tmp_path) -> list[str]:
    log = tmp_path / "whole.log"
    write_log(drive, messages, log)
    return log.read_text().splitlines(keepends=True)


@pytest.mark.parametrize("where", ["middle", "last"])
def test_a_far_timestamp_is_not_stepped_through(where, drive, messages, dbc, estimator_fmu, tmp_path):
    """One timestamp's first digit changed (about 8e9 s ahead): a lone frame in the middle is a broken
    timestamp (skipped), the last frame a jump of the log's time; neither is stepped through."""
    lines = candump_lines(drive, messages, tmp_path)
    number = len(lines) // 2 if where == "middle" else len(lines)
    lines[number - 1] = "(9" + lines[number - 1][2:]
    log = tmp_path / "far.log"
    log.write_text("".join(lines))
    out = tmp_path / "out"
    started = time.perf_counter()
    done = harness("replay", str(log), "--dbc", str(dbc), "--vehicle", VEHICLE, "--out", str(out), "--fmu",
                   str(estimator_fmu), timeout=20)
    took = time.perf_counter() - started
    assert done.returncode == 1 and done.stderr.count("\n") == 1, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    forces = pd.read_parquet(out / "forces.parquet")
    if where == "middle":
        assert f"damaged: frame {number} is stamped 8e+09 s after the frame before it" in done.stderr
        assert summary["damaged"][0]["kind"] == "broken timestamp" and summary["jumps_s"] == []
        assert len(forces) == len(estimates_of(drive, "st")) and summary["duration_s"] == pytest.approx(DURATION)
    else:
        assert "1 jump(s) of the log's time longer than --max-gap (3.00-8000000003.00 s)" in done.stderr
        assert summary["jumps_s"] == [[pytest.approx(DURATION), pytest.approx(8e9, rel=1e-3)]]
        assert len(forces) == len(estimates_of(drive, "st")) + 1  # the rows up to 3 s and the last frame's
    print(f"far timestamp ({where}): replayed in {took:.1f} s")


def test_a_killed_replay_leaves_no_half_written_output(drive, messages, dbc, estimator_fmu, tmp_path):
    log = tmp_path / "drive.blf"
    write_log(drive, messages, log)
    out = tmp_path / "out"
    out.mkdir()
    process = subprocess.Popen([sys.executable, "-m", "harness", "replay", str(log), "--dbc", str(dbc), "--vehicle",
                                VEHICLE, "--out", str(out), "--fmu", str(estimator_fmu)], cwd=ROOT,
                               env={**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'fmu_src'}"},
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not list(out.glob("forces*")) and time.monotonic() < deadline:  # it has started writing
            time.sleep(0.002)
        assert process.poll() is None, "the replay ended before it could be killed"
        process.kill()
    finally:
        process.wait()
    left = sorted(path.name for path in out.iterdir())
    assert left and all(".partial." in name for name in left), left


def test_gap_steps_leave_the_csv_fields_empty(drive, messages, dbc, estimator_fmu, tmp_path):
    log = tmp_path / "stop.blf"
    write_log(drive, messages, log, LogFaults(stop=("EBC1", 2.0)))
    with pytest.raises(ReplayGapError):
        replay_log(log, dbc, VEHICLE, estimator_fmu, tmp_path / "out", STEP, observer=OBSERVER, quiet=True)
    with (tmp_path / "out" / "forces.csv").open(newline="") as file:
        rows = list(csv.reader(file))
    header, rows = rows[0], rows[1:]
    forces = [header.index(f"{name} [N]") for name in FORCE_NAMES]
    gap_rows = [row for row in rows if row[-1] == "1"]
    assert gap_rows and all(row[i] == "" for row in gap_rows for i in forces)
    assert all(row[i] not in ("", "nan") for row in rows if row[-1] == "0" for i in forces)


def blf_header_flip(offset: int, bit: int):
    """A BLF with one bit of its header flipped (FILE_HEADER_STRUCT of python-can's blf.py)."""
    def damage(data: bytes) -> bytes:
        flipped = bytearray(data)
        flipped[offset] ^= 1 << bit
        return bytes(flipped)
    return damage


DAMAGED = {  # a log written by can-log, damaged: (format, damage of its bytes, what the replay names)
    "blf cut at 3000 bytes": (".blf", lambda d: d[:3000], "its header counts [0-9]+ objects, the file holds "
                              "[0-9]+ frames; its header states [0-9]+ bytes, the file has 3000; its header's stop "
                              "time is 3.000 s, the last frame is at 0.3"),
    "blf cut at 40 %": (".blf", lambda d: d[:len(d) * 2 // 5], "its header counts"),
    "blf cut by 1 byte": (".blf", lambda d: d[:-1], "its header states [0-9]+ bytes, the file has"),
    "blf object count flipped": (".blf", blf_header_flip(33, 2), "its header counts [0-9]+ objects"),
    "blf file size flipped": (".blf", blf_header_flip(17, 5), "its header states [0-9]+ bytes"),
    "blf stop time flipped": (".blf", blf_header_flip(68, 1), "its header's stop time is 1.000 s, the last frame "
                              "is at 3.000 s"),
    "blf start time flipped": (".blf", blf_header_flip(52, 2), "its header's stop time"),
    "asc cut mid-file": (".asc", lambda d: d[:len(d) // 2], "it does not end with `End TriggerBlock`"),
    "asc without end marker": (".asc", lambda d: d[:d.rindex(b"End")], "it does not end with `End TriggerBlock`"),
    "candump cut mid-line": (".log", lambda d: d[:d.index(b"\n", len(d) // 2) + 30], "its last line has no end"),
    "candump cut in the data": (".log", lambda d: d[:d.index(b"#", len(d) // 2) + 5],
                                "does not decode: .*; its last line has no end"),
}


@pytest.mark.parametrize("case", DAMAGED)
def test_a_cut_or_damaged_log_is_named_and_flagged(case, drive, messages, dbc, estimator_fmu, tmp_path):
    suffix, damage, found = DAMAGED[case]
    whole = tmp_path / f"whole{suffix}"
    write_log(drive, messages, whole)
    log = tmp_path / f"damaged{suffix}"
    log.write_bytes(damage(whole.read_bytes()))
    out = tmp_path / "out"
    with pytest.raises(ReplayGapError, match=f"damaged: .*{found}") as flagged:
        replay_log(log, dbc, VEHICLE, estimator_fmu, out, STEP, observer=OBSERVER, quiet=True)
    assert "\n" not in str(flagged.value)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["damaged"] and summary == flagged.value.summary
    assert sorted(path.name for path in out.iterdir()) == sorted(summary["files"])


def test_a_cut_mf4_is_one_line_at_any_length(drive, messages, dbc, estimator_fmu, tmp_path):
    """asammdf cannot open an MF4 file cut anywhere: one line, exit status 2, nothing printed after it."""
    whole = tmp_path / "whole.mf4"
    write_log(drive, messages, whole)
    data = whole.read_bytes()
    script = ["import sys", "from harness.__main__ import main", "codes = []"]
    for length in (100, len(data) // 3, len(data) - 1):
        cut = tmp_path / f"cut{length}.mf4"
        cut.write_bytes(data[:length])
        script.append(f"codes.append(main(['replay', {str(cut)!r}, '--dbc', {str(dbc)!r}, '--vehicle', {VEHICLE!r}, "
                      f"'--out', {str(tmp_path / 'out')!r}, '--fmu', {str(estimator_fmu)!r}]))")
    script.append("print(codes)")
    done = subprocess.run([sys.executable, "-c", "\n".join(script)], cwd=ROOT, capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'fmu_src'}"}, timeout=120)
    assert done.stdout.strip() == "[2, 2, 2]", done.stdout + done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 3 and all("is not a readable MF4 log (not one, or cut or damaged)" in line
                                   for line in lines), done.stderr
    assert not list((tmp_path / "out").glob("forces*"))


def test_exit_statuses_mean_one_thing(drive, messages, dbc, estimator_fmu, tmp_path):
    """0 done; 1 done with gaps or damage flagged; 2 usage or input error, nothing written."""
    log = tmp_path / "drive.log"
    write_log(drive, messages, log)
    lacking = tmp_path / "lacking.dbc"
    lacking.write_text("\n".join(line for line in dbc.read_text().splitlines() if "ASC4" not in line))
    out = tmp_path / "out"
    common = ["--vehicle", VEHICLE, "--out", str(out), "--fmu", str(estimator_fmu)]
    for arguments, message in (
            ([str(tmp_path / "none.log"), "--dbc", str(dbc)], "none.log not found"),
            ([str(lacking), "--dbc", str(dbc)], "not a CAN log extension"),
            ([str(tmp_path / "whole.mf4"), "--dbc", str(dbc)], "whole.mf4 not found"),
            ([str(log), "--dbc", str(lacking)], "has no message ASC4"),
            ([str(log), "--dbc", str(tmp_path / "none.dbc")], "none.dbc not found: `python build_fmu.py` writes the "
                                                               "trucks' DBC, dist/truck_j1939.dbc"),
            ([str(log), "--dbc", str(dbc), "--step", "1"], "argument --step")):
        done = harness("replay", *arguments, *common)
        assert done.returncode == 2 and done.stderr.count("\n") == 1 and message in done.stderr, done.stderr
        assert not out.exists() or not list(out.iterdir())
    assert "Exit status: 0 done; 1 done but gaps" in " ".join(harness("replay", "--help").stdout.split())


@pytest.mark.parametrize("arguments, message", [
    (["--stop", "EBC1@20"], "--stop at 20 s is outside the log, which lasts 8 s: give a time >= 0 and < 8 s"),
    (["--bus-off", "8+1"], "--bus-off at 8 s is outside the log, which lasts 8 s"),
    (["--duration", "100"], "--duration 100 s is longer than the step_steer manoeuvre: give a time > 0 and <= 8 s"),
    (["--duration", "2", "--stop", "EBC1@3"], "--stop at 3 s is outside the log, which lasts 2 s")])
def test_can_log_refuses_faults_and_durations_beyond_the_scenario(arguments, message, plant_fmu, dbc, tmp_path,
                                                                  capsys):
    from harness.__main__ import main
    log = tmp_path / "never_written.blf"
    code = main(["can-log", "--scenario", "step_steer", "--out", str(log), "--plant", str(plant_fmu), "--dbc",
                 str(dbc), *arguments])
    error = capsys.readouterr().err
    assert code == 2 and error.count("\n") == 1 and message in error, error
    assert not list(tmp_path.iterdir())
