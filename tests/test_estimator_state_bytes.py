"""The estimator FMUs' saved state as bytes: one format for the Python and the native FMU
(truck_contact_forces/fmu_state.py in the bytes of truck_contract/state_bytes.py; the native FMU's
fmi2_estimator.c writes the same bytes).

- a state serialised by either FMU restores in the other (and in itself) and continues bitwise
  alike, and serialises again to the same bytes: the two FMUs hold one state;
- the bytes are the format's: the FMU binary's header, the magic, version, count and layout hash,
  the values, the checksum; the layout is the one the generated C has;
- bytes that are not such a state are refused by both FMUs, with the same reason: random,
  empty, cut, extended, bit-flipped, another version or layout, the plant's state; and values that
  are no state of the FMU under a correct checksum (NaN, a flag of 0.5, n_substeps 5000,
  a Boolean of 7). Each FMU is usable after. Run in a child process, with a timeout.
- the Python side alone: a refusal's marker and an error while serialising.
"""

from __future__ import annotations

import dataclasses
import json
import math
import random
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from fmu_build.equations import generate
from harness.fmu_runner import FmuInstance
from test_fmu_in_host import STEP, drive_estimator, start
from truck_contact_forces import fmu_state
from truck_contract.state_bytes import fnv1a
from truck_contact_forces.interface import estimator_variables
from truck_plant.prescribed_forces import PaperScenario, generate as generate_signals

ROOT = Path(__file__).resolve().parents[1]
GUARD_HEADER = 8  # b"TGSTATE" and the FMI state machine's state, before the values' header
HEADER = struct.Struct("<8sIIQ")
LAYOUT = fmu_state.LAYOUT


@pytest.fixture(scope="module")
def signals(mining_truck):
    return generate_signals(PaperScenario(duration=2.5), STEP, mining_truck)


@pytest.fixture(scope="module")
def fmus(estimator_fmu, native_fmu):
    return {"python": estimator_fmu, "native": native_fmu}


def saved_mid_run(fmu_path: Path, mining_truck, signals) -> tuple[bytes, np.ndarray]:
    """The bytes after 100 samples, and the forces of samples 100..159 from there."""
    fmu = FmuInstance(fmu_path, "saving")
    try:
        start(fmu, dataclasses.asdict(mining_truck))
        drive_estimator(fmu, signals, 0, 100)
        state = fmu.call(fmu.slave.getFMUstate)
        data = bytes(fmu.call(fmu.slave.serializeFMUstate, state))
        assert bytes(fmu.call(fmu.slave.serializeFMUstate, state)) == data  # one state, one byte string
        ahead = drive_estimator(fmu, signals, 100, 160)
        fmu.call(fmu.slave.freeFMUstate, state)
    finally:
        fmu.close()
    return data, ahead


@pytest.fixture(scope="module")
def saved(fmus, mining_truck, signals):
    return {name: saved_mid_run(path, mining_truck, signals) for name, path in fmus.items()}


def test_both_fmus_save_the_same_bytes(saved):
    (python, python_ahead), (native, native_ahead) = saved["python"], saved["native"]
    assert python == native
    np.testing.assert_array_equal(python_ahead, native_ahead)


@pytest.mark.parametrize("source, target", [("python", "native"), ("native", "python"), ("python", "python"),
                                            ("native", "native")])
def test_a_state_of_either_fmu_continues_bitwise_in_the_other(source, target, fmus, saved, mining_truck, signals):
    data, ahead = saved[source]
    fmu = FmuInstance(fmus[target], "restoring")
    try:
        start(fmu, dataclasses.asdict(mining_truck))
        fresh = drive_estimator(fmu, signals, 0, 60)  # this instance elsewhere: the bytes must carry it all
        state = fmu.call(fmu.slave.deSerializeFMUstate, data)
        fmu.call(fmu.slave.setFMUstate, state)
        assert bytes(fmu.call(fmu.slave.serializeFMUstate, fmu.call(fmu.slave.getFMUstate))) == data
        from_bytes = drive_estimator(fmu, signals, 100, 160)
        assert not fmu.log.errors()
    finally:
        fmu.close()
    np.testing.assert_array_equal(from_bytes, ahead)
    assert np.abs(ahead[-1] - ahead[0]).max() > 1.0 and np.abs(fresh - ahead).max() > 1.0


def test_the_bytes_are_the_formats_and_its_layout_the_generated_cs(saved):
    data, _ = saved["python"]
    assert data[:7] == b"TGSTATE" and data[7] == 4  # stepping (fmi2ExitInitializationMode done)
    magic, version, count, layout = HEADER.unpack_from(data, GUARD_HEADER)
    assert (magic, version, count, layout) == (LAYOUT.magic, LAYOUT.version, LAYOUT.value_count, LAYOUT.layout_hash)
    assert len(data) == GUARD_HEADER + HEADER.size + 8 * count + 8
    assert LAYOUT.unpack(data[GUARD_HEADER:])[0] == pytest.approx(1.0)  # the time after 100 steps of 10 ms
    layout_header = generate()["estimator_state.h"]
    assert f"#define FMU_STATE_VALUE_COUNT {count}\n" in layout_header
    assert f"#define FMU_STATE_LAYOUT_HASH 0x{layout:016x}ull\n" in layout_header
    names = LAYOUT.slots
    assert names[1:1 + len(estimator_variables())] == tuple(f"value[{v.name}]" for v in estimator_variables())


def crafted(data: bytes, change, layout=LAYOUT) -> bytes:
    """`data` with its values changed by `change(values, index_of)`, under a correct checksum."""
    values = layout.unpack(data[GUARD_HEADER:])
    change(values, layout.slots.index)
    return data[:GUARD_HEADER] + layout.pack(values)


def with_header(data: bytes, **fields) -> bytes:
    """`data` with header fields replaced (magic, version, count, layout) and a correct checksum."""
    header = dict(zip(("magic", "version", "count", "layout"), HEADER.unpack_from(data, GUARD_HEADER)), **fields)
    body = HEADER.pack(*header.values()) + data[GUARD_HEADER + HEADER.size:-8]
    return data[:GUARD_HEADER] + body + struct.pack("<Q", fnv1a(body))


def set_value(name: str, value: float):
    def change(values, index_of):
        values[index_of(name)] = value
    return change


def damaged_cases(data: bytes, plant_bytes: bytes) -> dict[str, tuple[bytes, str]]:
    """{case: (bytes, the reason both FMUs give)}."""
    rng = random.Random(2026)
    end = len(data)
    cases = {
        "random": (bytes(rng.getrandbits(8) for _ in range(end)), "not a state"),
        "random behind the header": (data[:GUARD_HEADER] + bytes(rng.getrandbits(8) for _ in range(4000)),
                                     "not a state of the estimator FMUs"),
        "the plant's state": (plant_bytes, "not a state of the estimator FMUs"),
        "two state machine states at once": (data[:7] + bytes([3]) + data[8:], "state machine code 3"),
        "another version": (with_header(data, version=2), "state format version 2; this FMU reads version 1"),
        "another layout": (with_header(data, layout=LAYOUT.layout_hash ^ 1), "a state of another build"),
        "another count": (with_header(data, count=LAYOUT.value_count - 1), "a state of another build"),
        "extended": (data + b"\0", "truncated or extended"),
        "a NaN force": (crafted(data, set_value("x.forces[3]", math.nan)), "a value that is not finite"),
        "an infinite time": (crafted(data, set_value("time", math.inf)), "a value that is not finite"),
        "dirty 0.5": (crafted(data, set_value("dirty", 0.5)), "a flag that is not 0 or 1"),
        "an input mask of 2^16": (crafted(data, set_value("committed_bad_inputs", 2.0 ** 16)),
                                  "a status or an input mask that is not one of this FMU"),
        "a status of 1e12 in the state vector": (crafted(data, set_value("before.status", 1e12)),
                                                 "a status or an input mask that is not one of this FMU"),
        "n_substeps 5000": (crafted(data, set_value("value[n_substeps]", 5000.0)), "parameters out of their ranges"),
        "a Boolean of 7": (crafted(data, set_value("value[estimate_valid]", 7.0)), "a Boolean that is not 0 or 1"),
    }
    for cut in (GUARD_HEADER + 4, GUARD_HEADER + 20, end // 2, end - 1):
        cases[f"cut at {cut}"] = (data[:cut], "truncated")
    for position in [GUARD_HEADER + 24, GUARD_HEADER + 1000, end - 9, end - 1] + rng.sample(range(40, end - 1), 6):
        flipped = bytearray(data)
        flipped[position] ^= 1 << rng.randrange(8)
        cases[f"bit flipped at {position}"] = (bytes(flipped), "checksum does not match")
    return cases


CHILD = textwrap.dedent("""
    import json, sys
    sys.path[:0] = [{root!r}, {fmu_src!r}]
    from harness.fmu_runner import FmuInstance, FmuLog, FmuRunError
    fmu_path, cases_path = sys.argv[1], sys.argv[2]
    cases = json.load(open(cases_path))
    fmu = FmuInstance(fmu_path, "child")
    results = {{}}
    try:
        fmu.call(fmu.slave.setupExperiment, None, 0.0, None)
        fmu.call(fmu.slave.enterInitializationMode)
        fmu.set_values(cases.pop("start"))
        fmu.call(fmu.slave.exitInitializationMode)
        good = fmu.call(fmu.slave.deSerializeFMUstate, bytes.fromhex(cases.pop("good")))
        for name, hex_bytes in cases.items():
            mark = len(fmu.log.messages)
            try:
                fmu.call(fmu.slave.deSerializeFMUstate, bytes.fromhex(hex_bytes))
                outcome = "accepted"
            except FmuRunError:
                outcome = "refused"
            log = [m for _, s, _, m in fmu.log.messages[mark:] if s in ("error", "fatal")]
            fmu.call(fmu.slave.setFMUstate, good)  # usable again
            fmu.call(fmu.slave.doStep, 1.0, 0.01)
            results[name] = [outcome, log]
    finally:
        fmu.close()
    print("RESULTS " + json.dumps(results))
""")


def deserialized_in_child(fmu_path: Path, start: dict, good: bytes, cases: dict[str, bytes],
                          tmp_path: Path) -> dict[str, list]:
    """{case: [outcome ("refused" or "accepted"), the error messages logged]} of fmi2DeSerializeFMUstate
    on the bytes of each case, in a child process (a host that crashes fails the test, not the session),
    started with `start`; after each, the state `good` is restored and a step taken."""
    payload = {"start": start, "good": good.hex(), **{name: raw.hex() for name, raw in cases.items()}}
    (tmp_path / "cases.json").write_text(json.dumps(payload))
    (tmp_path / "child.py").write_text(CHILD.format(root=str(ROOT), fmu_src=str(ROOT / "fmu_src")))
    done = subprocess.run([sys.executable, "child.py", str(fmu_path), "cases.json"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    results = json.loads(next(line for line in done.stdout.splitlines() if line.startswith("RESULTS "))[8:])
    assert results.keys() == cases.keys()
    return results


@pytest.mark.parametrize("which", ["python", "native"])
def test_bytes_that_are_no_state_are_refused_by_both_with_the_reason(which, fmus, saved, plant_fmu, mining_truck,
                                                                     tmp_path):
    data, _ = saved["python"]
    plant = FmuInstance(plant_fmu, "plant")
    try:
        plant.call(plant.slave.setupExperiment, None, 0.0, None)
        plant.call(plant.slave.enterInitializationMode)
        plant.call(plant.slave.exitInitializationMode)
        plant_bytes = bytes(plant.call(plant.slave.serializeFMUstate, plant.call(plant.slave.getFMUstate)))
    finally:
        plant.close()
    cases = damaged_cases(data, plant_bytes)
    results = deserialized_in_child(fmus[which], dataclasses.asdict(mining_truck), data,
                                    {name: raw for name, (raw, _) in cases.items()}, tmp_path)
    for name, (outcome, log) in results.items():
        assert outcome == "refused", (name, log)
        assert any(cases[name][1] in message and "fmi2DeSerializeFMUstate" in message for message in log), (name, log)


SLAVE_CHILD = textwrap.dedent("""
    import json, sys
    sys.path[:0] = [{fmu_src!r}]
    import contact_force_estimator_fmu as script
    cls = script.ContactForceEstimator
    out = {{}}
    # no live instance: nothing to log through; the marker carries the reason
    refused = cls._fmu_state_from_bytes(b"junk")
    out["marker"] = [type(refused).__name__, refused.reason]
    slave = cls(instance_name="in process", resources=".")
    refused = cls._fmu_state_from_bytes(b"TCFFLAT1\\x01\\x00")
    slave._set_fmu_state(refused)  # fmi2SetFMUstate given the marker: refused with its reason
    # values that are not a state: fmi2SerializeFMUstate logs an error and gives no bytes
    out["bytes"] = len(cls._fmu_state_to_bytes([0.0, 1.0, 2.0]))
    out["good bytes"] = len(cls._fmu_state_to_bytes(slave._get_fmu_state()))
    out["log"] = [[m.status.name, m.msg] for m in slave.log_queue]
    print("RESULTS " + json.dumps(out))
""")


def test_the_refusal_marker_and_the_serialising_error(tmp_path):
    script = tmp_path / "slave_child.py"
    script.write_text(SLAVE_CHILD.format(fmu_src=str(ROOT / "fmu_src")))
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    out = json.loads(next(line for line in done.stdout.splitlines() if line.startswith("RESULTS "))[8:])
    assert out["marker"] == ["RefusedState", "truncated: 4 bytes, shorter than a state's header"]
    log = {message: status for status, message in out["log"]}
    assert log.get("fmi2DeSerializeFMUstate: refused: truncated: 10 bytes, shorter than a state's header") == "error"
    assert any(m.startswith("_set_fmu_state failed: ValueError: fmi2SetFMUstate: the state from "
                            "fmi2DeSerializeFMUstate was refused: truncated") and s == "error"
               for m, s in log.items()), log
    assert out["bytes"] == 0 and out["good bytes"] == HEADER.size + 8 * LAYOUT.value_count + 8
    assert log.get(f"fmi2SerializeFMUstate: the state cannot be serialised: 3 values, a state has "
                   f"{LAYOUT.value_count}") == "error", log
