"""The byte form of the plant FMU's state (fmi2SerializeFMUstate / fmi2DeSerializeFMUstate):
data only, checked when read back (fmu_src/fmu_state_format.py). The estimator FMUs save their flat
state vector in a format of their own (tests/test_estimator_state_bytes.py); here they only refuse
what is not that, pickles included.

A state from bytes replays exactly (plant integrator, rough road and sensor
noise). Bytes that are not such a state are refused at fmi2DeSerializeFMUstate with fmi2Error
and the reason in the log: pickles (which would run a command: tried in a child process),
random, truncated or bit-flipped bytes, the other FMU's state, another format version, JSON
naming a class outside the allow-list. The instance works again after fmi2SetFMUstate with a
good state, or fmi2Reset.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import pickle
import random
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from harness.fmu_runner import FmuInstance, FmuLog, FmuRunError
from test_fmu_in_host import STEP, drive_estimator, drive_plant, start  # the same host drivers
from truck_plant.prescribed_forces import PaperScenario, generate

ROOT = Path(__file__).resolve().parents[1]
GUARD_HEADER = 8  # the native guard's b"TGSTATE" + state machine code, before the Python side's bytes
MAGIC = b"TCFSTATE"
PLANT_START = {"vehicle": "road_truck_18t", "sensor_profile": 2, "sensor_seed": 11, "road_class": 4,
               "initial_speed": 15.0}  # realistic sensors (noise), ISO 8608 class D road


@pytest.fixture(scope="module")
def signals(mining_truck):
    return generate(PaperScenario(duration=2.5), STEP, mining_truck)


# -- the layout, written out here independently of fmu_state_format ------------------------------

def split(serialized: bytes) -> tuple[bytes, str, int, bytes]:
    """(guard header, model, version, payload) of the bytes fmi2SerializeFMUstate wrote."""
    guard, data = serialized[:GUARD_HEADER], serialized[GUARD_HEADER:]
    assert guard[:7] == b"TGSTATE" and data[:8] == MAGIC
    version, name_length = struct.unpack_from(">HH", data, 8)
    model = data[12:12 + name_length].decode()
    (length,) = struct.unpack_from(">Q", data, 12 + name_length)
    payload = data[12 + name_length + 8 + 32:]
    assert len(payload) == length
    return guard, model, version, payload


def pack(guard: bytes, model: str, payload: bytes, version: int = 1) -> bytes:
    """Bytes in the layout, with a correct size and SHA-256: only what the test changed is wrong."""
    name = model.encode()
    head = MAGIC + struct.pack(">HH", version, len(name)) + name + struct.pack(">Q", len(payload))
    return guard + head + hashlib.sha256(head + payload).digest() + payload


# -- helpers ----------------------------------------------------------------------------------------

def errors_since(fmu: FmuInstance, mark: int) -> str:
    """The error messages `fmu` logged since message `mark` of its log.

    FMPy's logger proxy calls the logger of the instance made last: instances alive at the same
    time share one FmuLog here, and each message names its instance."""
    return "\n".join(message for instance, status, _, message in fmu.log.messages[mark:]
                     if status in ("error", "fatal") and instance == fmu.slave.instanceName)


def refused_at_deserialize(fmu: FmuInstance, data: bytes) -> str:
    """fmi2DeSerializeFMUstate refuses `data` with fmi2Error; the error messages it logged."""
    mark = len(fmu.log.messages)
    with pytest.raises(FmuRunError, match="fmi2DeSerializeFMUstate"):
        fmu.call(fmu.slave.deSerializeFMUstate, data)
    logged = errors_since(fmu, mark)
    assert "fmi2DeSerializeFMUstate: refused:" in logged
    return logged


@pytest.fixture(scope="module")
def estimator_mid_run(estimator_fmu, mining_truck, signals):
    """The estimator's bytes after 100 samples, and the forces of samples 100..159 from there."""
    fmu = FmuInstance(estimator_fmu, "estimator bytes")
    try:
        start(fmu, dataclasses.asdict(mining_truck))
        drive_estimator(fmu, signals, 0, 100)
        state = fmu.call(fmu.slave.getFMUstate)
        serialized = fmu.call(fmu.slave.serializeFMUstate, state)
        again = fmu.call(fmu.slave.serializeFMUstate, state)
        ahead = drive_estimator(fmu, signals, 100, 160)
    finally:
        fmu.close()
    assert again == serialized  # the same state, the same bytes
    return serialized, ahead


@pytest.fixture(scope="module")
def plant_mid_run(plant_fmu):
    fmu = FmuInstance(plant_fmu, "plant bytes")
    try:
        start(fmu, PLANT_START)
        drive_plant(fmu, 0, 50)
        serialized = fmu.call(fmu.slave.serializeFMUstate, fmu.call(fmu.slave.getFMUstate))
        ahead = drive_plant(fmu, 50, 90)
    finally:
        fmu.close()
    return serialized, ahead


# -- 1. round trip ------------------------------------------------------------------------------------

def test_plant_bytes_replay_the_integrator_road_and_sensor_noise(plant_fmu, plant_mid_run):
    serialized, ahead = plant_mid_run
    payload = json.loads(split(serialized)[3])
    text = json.dumps(payload)
    assert '"$": "generator"' in text and '"bit_generator": "PCG64"' in text  # the sensor noise's generator
    assert "truck_plant.road.RoadProfile" in text
    fmu = FmuInstance(plant_fmu, "plant from bytes")
    try:
        start(fmu, {**PLANT_START, "sensor_seed": 12})  # other noise: only the bytes can give the same
        other = drive_plant(fmu, 0, 40)
        fmu.call(fmu.slave.setFMUstate, fmu.call(fmu.slave.deSerializeFMUstate, serialized))
        replay = drive_plant(fmu, 50, 90)
        fmu.call(fmu.slave.setFMUstate, fmu.call(fmu.slave.deSerializeFMUstate, serialized))
        replay_again = drive_plant(fmu, 50, 90)
        assert not fmu.log.errors()
    finally:
        fmu.close()
    np.testing.assert_array_equal(replay, ahead)
    np.testing.assert_array_equal(replay_again, ahead)
    assert not np.array_equal(other, ahead)


def test_plant_noise_differs_without_the_generator_state(plant_fmu, plant_mid_run):
    """The replay above is exact because of the generator's state: dropping it changes the outputs."""
    serialized, ahead = plant_mid_run
    guard, model, _, payload = split(serialized)
    tree = json.loads(payload)
    # the PCG64 state integer, one more: a valid generator state that is not the saved one
    generator = _find(tree, lambda node: node.get("$") == "generator")
    inner = generator["state"]["items"]["state"]["items"]
    inner["state"] += 1
    fmu = FmuInstance(plant_fmu, "plant changed noise")
    try:
        start(fmu, PLANT_START)
        fmu.call(fmu.slave.setFMUstate, fmu.call(fmu.slave.deSerializeFMUstate,
                                                 pack(guard, model, json.dumps(tree).encode())))
        changed = drive_plant(fmu, 50, 90)
    finally:
        fmu.close()
    assert not np.array_equal(changed, ahead)


def _find(node, predicate):
    if isinstance(node, dict):
        if predicate(node):
            return node
        children = node.values()
    elif isinstance(node, list):
        children = node
    else:
        return None
    for child in children:
        found = _find(child, predicate)
        if found is not None:
            return found
    return None


# -- 2. pickles, in a child process ---------------------------------------------------------------

CHILD = textwrap.dedent("""
    import json, os, pickle, resource, sys, time
    sys.path[:0] = [{root!r}, {fmu_src!r}]
    from harness.fmu_runner import FmuInstance, FmuLog, FmuRunError

    class Command:
        def __init__(self, command):
            self.command = command
        def __reduce__(self):
            return (os.system, (self.command,))

    fmu_path, cases_path = sys.argv[1], sys.argv[2]
    cases = json.load(open(cases_path))
    fmu = FmuInstance(fmu_path, "child")
    results = []
    try:
        start = cases.pop("start")
        fmu.call(fmu.slave.setupExperiment, None, 0.0, None)
        fmu.call(fmu.slave.enterInitializationMode)
        fmu.set_values(start)
        fmu.call(fmu.slave.exitInitializationMode)
        good = fmu.call(fmu.slave.serializeFMUstate, fmu.call(fmu.slave.getFMUstate))
        for name, case in cases.items():
            if "pickle_command" in case:
                body = pickle.dumps(Command(case["pickle_command"]), protocol=case.get("protocol", 4))
            elif "nest_key" in case:  # a long key repeated at each level of nested dicts
                key, depth = "k" * case["nest_key"], case["depth"]
                body = "".join(['{{"$":"dict","id":%d,"items":{{"%s":' % (i, key) for i in range(depth)]
                               + ["1"] + ["}}}}"] * depth).encode()
            else:
                body = bytes.fromhex(case["hex"])
            if case["form"] == "raw":
                data = body
            elif case["form"] == "guard":
                data = good[:8] + body
            else:  # the valid header of this FMU, the body as payload, a correct checksum
                import hashlib, struct
                model = case["model"].encode()
                head = b"TCFSTATE" + struct.pack(">HH", 1, len(model)) + model + struct.pack(">Q", len(body))
                data = good[:8] + head + hashlib.sha256(head + body).digest() + body
            mark = len(fmu.log.messages)
            outcome = {{"deserialize": "ok", "set": None}}
            peak_before = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                              int(open("/proc/self/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024)
            began = time.perf_counter()
            try:
                state = fmu.call(fmu.slave.deSerializeFMUstate, data)
            except FmuRunError:
                outcome["deserialize"] = "error"
            outcome["seconds"] = time.perf_counter() - began
            outcome["peak_growth_mb"] = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - peak_before) / 1024
            del data
            if outcome["deserialize"] == "ok":
                try:
                    fmu.call(fmu.slave.setFMUstate, state)
                    outcome["set"] = "ok"
                    fmu.call(fmu.slave.doStep, 0.0, 0.01)  # a state that hangs a step: the child's timeout
                    outcome["step"] = "ok"
                except FmuRunError:
                    outcome["set"] = outcome["set"] or "error"
            outcome["log"] = [m for _, s, _, m in fmu.log.messages[mark:] if s in ("error", "fatal")]
            # usable again: a good state, then a step
            fmu.call(fmu.slave.setFMUstate, fmu.call(fmu.slave.deSerializeFMUstate, good))
            fmu.call(fmu.slave.doStep, 0.0, 0.01)
            outcome["usable_after"] = True
            results.append([name, outcome])
    finally:
        fmu.close()
    print("RESULTS " + json.dumps(results))
""")


def run_child(fmu_path: Path, cases: dict, tmp_path: Path, timeout: float = 300) -> dict:
    cases_path = tmp_path / "cases.json"
    cases_path.write_text(json.dumps(cases))
    script = tmp_path / "child.py"
    script.write_text(CHILD.format(root=str(ROOT), fmu_src=str(ROOT / "fmu_src")))
    done = subprocess.run([sys.executable, str(script), str(fmu_path), str(cases_path)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stdout + done.stderr
    line = next(line for line in done.stdout.splitlines() if line.startswith("RESULTS "))
    return dict(json.loads(line[len("RESULTS "):]))


class _Command:
    def __init__(self, command):
        self.command = command

    def __reduce__(self):
        return (os.system, (self.command,))


def test_the_pickle_payload_is_live(tmp_path):
    """The attack is real: unpickling this payload (in a child process) runs the command."""
    control = tmp_path / "control"
    payload = pickle.dumps(_Command(f"touch {control}"))
    subprocess.run([sys.executable, "-c", "import pickle, sys; pickle.loads(bytes.fromhex(sys.argv[1]))",
                    payload.hex()], check=True, timeout=60)
    assert control.exists()


@pytest.mark.parametrize("which", ["estimator", "plant"])
def test_a_pickle_that_runs_a_command_is_refused(which, estimator_fmu, plant_fmu, mining_truck, tmp_path):
    fmu_path, model, start_values = {
        "estimator": (estimator_fmu, "ContactForceEstimator", dataclasses.asdict(mining_truck)),
        "plant": (plant_fmu, "TruckPlant", PLANT_START)}[which]
    pwned = tmp_path / "pwned"
    command = f"touch {pwned}"
    cases = {"start": start_values}
    for protocol in (2, 4, 5):
        cases[f"raw pickle {protocol}"] = {"pickle_command": command, "protocol": protocol, "form": "raw"}
        cases[f"pickle {protocol} behind the guard header"] = {"pickle_command": command, "protocol": protocol,
                                                               "form": "guard"}
        cases[f"pickle {protocol} as the payload of a valid header"] = {
            "pickle_command": command, "protocol": protocol, "form": "header", "model": model}
    results = run_child(fmu_path, cases, tmp_path)
    assert not pwned.exists(), "a state ran a command"
    assert len(results) == 9
    for name, outcome in results.items():
        assert outcome["deserialize"] == "error", (name, outcome)
        assert outcome["usable_after"]
        log = "\n".join(outcome["log"])
        if which == "estimator":  # the flat format: not its magic
            assert "not a state of the estimator FMUs" in log, (name, log)
        elif "valid header" in name:
            assert "the payload is not valid JSON" in log, (name, log)
        else:
            assert "not a state of this FMU" in log, (name, log)


# -- 3. damaged and foreign bytes ---------------------------------------------------------------------

def test_damaged_bytes_are_refused_with_the_reason(plant_fmu, plant_mid_run):
    serialized, ahead = plant_mid_run
    guard, model, _, payload = split(serialized)
    name_end = GUARD_HEADER + 12 + len(model)
    fmu = FmuInstance(plant_fmu, "damaged")
    try:
        start(fmu, PLANT_START)
        good = fmu.call(fmu.slave.deSerializeFMUstate, serialized)
        rng = random.Random(2024)

        def refused(data: bytes, reason: str) -> None:
            assert reason in refused_at_deserialize(fmu, data)
            fmu.call(fmu.slave.setFMUstate, good)  # usable again

        refused(bytes(rng.getrandbits(8) for _ in range(len(serialized))), "not a state of this FMU")
        refused(guard + bytes(rng.getrandbits(8) for _ in range(4000)), "not a state of this FMU")
        refused(b"", "not a state of this FMU")
        refused(guard, "not a state of this FMU")
        for cut in (GUARD_HEADER + 4, GUARD_HEADER + 10, name_end - 2, name_end + 20):
            refused(serialized[:cut], "truncated")
        for cut in (name_end + 40, len(serialized) // 2, len(serialized) - 1):
            refused(serialized[:cut], "size does not match")
        refused(serialized + b"\0", "size does not match")
        # one flipped bit: in the guard's header, the magic, version, model, length, checksum, payload
        positions = [0, 7, GUARD_HEADER, GUARD_HEADER + 9, GUARD_HEADER + 12, name_end - 1, name_end + 3,
                     name_end + 7, name_end + 8, name_end + 39, name_end + 40, len(serialized) - 1]
        positions += rng.sample(range(name_end + 41, len(serialized) - 1), 20 - len(positions))
        assert len(set(positions)) == 20
        for position in positions:
            flipped = bytearray(serialized)
            flipped[position] ^= 1 << rng.randrange(8)
            mark = len(fmu.log.messages)
            with pytest.raises(FmuRunError, match="fmi2DeSerializeFMUstate"):
                fmu.call(fmu.slave.deSerializeFMUstate, bytes(flipped))
            logged = errors_since(fmu, mark)
            reasons = ("checksum does not match", "not a state of this FMU", "size does not match", "truncated",
                       "FMU, not of a TruckPlant FMU", "state format version",
                       "the bytes are not a state of TruckPlant")  # the guard's header
            assert any(reason in logged for reason in reasons), (position, logged)
            if position >= name_end + 40:
                assert "checksum does not match" in logged, (position, logged)
            fmu.call(fmu.slave.setFMUstate, good)
        after = drive_plant(fmu, 50, 90)
    finally:
        fmu.close()
    np.testing.assert_array_equal(after, ahead)


def test_the_other_fmus_state_and_another_version_are_refused(estimator_fmu, plant_fmu, mining_truck,
                                                              estimator_mid_run, plant_mid_run):
    estimator_bytes, _ = estimator_mid_run
    plant_bytes, plant_ahead = plant_mid_run
    guard, model, _, payload = split(plant_bytes)
    log = FmuLog()
    estimator = FmuInstance(estimator_fmu, "given the plant's", log)
    plant = FmuInstance(plant_fmu, "given the estimator's", log)
    try:
        start(estimator, dataclasses.asdict(mining_truck))
        start(plant, PLANT_START)
        assert "not a state of the estimator FMUs" in refused_at_deserialize(estimator, plant_bytes)
        assert "not a state of this FMU" in refused_at_deserialize(plant, estimator_bytes)
        # the estimator's payload under the plant's name (a correct checksum): not the plant's JSON
        assert "the payload is not valid JSON" in refused_at_deserialize(
            plant, pack(guard, model, estimator_bytes[GUARD_HEADER:]))
        # an estimator class in the plant's JSON: the plant has no truck_contact_forces package
        assert "is not allowed in a state" in refused_at_deserialize(plant, pack(guard, model, json.dumps(
                {"$": "object", "class": "truck_contact_forces.estimator.EstimatorState", "id": 1,
                 "fields": {}}).encode()))
        for version in (0, 2, 65535):
            assert f"state format version {version}; this FMU reads version 1 only" in \
                refused_at_deserialize(plant, pack(guard, model, payload, version))
        # the previous in-memory format's name inside a valid header
        old = json.loads(payload)
        old["items"]["format"] = "truck-contact-forces FMU state 2"
        assert "not the expected structure: format" in refused_at_deserialize(
            plant, pack(guard, model, json.dumps(old).encode()))
        # usable again: by fmi2Reset (then a new start), and by a good state
        plant.call(plant.slave.reset)
        start(plant, PLANT_START)
        drive_plant(plant, 0, 5)
        plant.call(plant.slave.setFMUstate, plant.call(plant.slave.deSerializeFMUstate, plant_bytes))
        replay = drive_plant(plant, 50, 90)
        estimator.call(estimator.slave.reset)
        start(estimator, dataclasses.asdict(mining_truck))
    finally:
        estimator.close()
        plant.close()
    np.testing.assert_array_equal(replay, plant_ahead)


def test_a_refusal_does_not_touch_another_instance(estimator_fmu, mining_truck, signals, estimator_mid_run):
    """The reason is logged by the instance that was called, not by another of the same FMU."""
    serialized, ahead = estimator_mid_run
    log = FmuLog()
    a = FmuInstance(estimator_fmu, "a", log)
    b = FmuInstance(estimator_fmu, "b", log)
    try:
        start(a, dataclasses.asdict(mining_truck))
        start(b, dataclasses.asdict(mining_truck))
        b.call(b.slave.setFMUstate, b.call(b.slave.deSerializeFMUstate, serialized))
        mark_b = len(b.log.messages)
        refused_at_deserialize(a, serialized[:-1])
        assert errors_since(b, mark_b) == ""
        from_b = drive_estimator(b, signals, 100, 160)
    finally:
        a.close()
        b.close()
    np.testing.assert_array_equal(from_b, ahead)


# -- 4. classes outside the allow-list --------------------------------------------------------------

def _replace_first_object(tree, replacement: dict):
    node = _find(tree, lambda n: n.get("$") == "object")
    node.clear()
    node.update(replacement)
    return tree


def test_json_naming_a_class_outside_the_allow_list_is_refused(plant_fmu, plant_mid_run, tmp_path):
    fmu_path, serialized, start_values = plant_fmu, plant_mid_run[0], PLANT_START
    guard, model, _, payload = split(serialized)
    pwned = tmp_path / "pwned"
    command = ["touch", str(pwned)]
    names = ["os.system", "subprocess.Popen", "builtins.eval", "posix.system",
             "truck_contract.vehicle.load_vehicle_parameters",  # a project function, not a class
             "truck_plant.road.np.random.Generator",            # a foreign class reached through a project module
             "truck_contract.os.system", "truck_contact_forces.subprocess.Popen"]
    cases = {"start": start_values}
    for name in names:
        fields = {"args": {"$": "list", "id": 10 ** 6, "items": command}, "command": " ".join(command)}
        tree = _replace_first_object(json.loads(payload), {"$": "object", "class": name, "id": 10 ** 6 + 1,
                                                           "fields": fields})
        body = json.dumps(tree).encode()
        cases[f"object {name}"] = {"hex": pack(guard, model, body)[GUARD_HEADER:].hex(), "form": "guard"}
        enum_tree = _replace_first_object(json.loads(payload), {"$": "enum", "class": name, "name": "system"})
        cases[f"enum {name}"] = {"hex": pack(guard, model, json.dumps(enum_tree).encode())[GUARD_HEADER:].hex(),
                                 "form": "guard"}
    # a project class, but a field that is not data
    tree = _replace_first_object(json.loads(payload), {"$": "object", "id": 10 ** 6, "fields": {"__class__": None},
                                                       "class": "truck_contract.vehicle.VehicleParameters"})
    cases["dunder field"] = {"hex": pack(guard, model, json.dumps(tree).encode())[GUARD_HEADER:].hex(), "form": "guard"}
    # an unknown kind
    tree = _replace_first_object(json.loads(payload), {"$": "pickle", "data": pickle.dumps(1).hex()})
    cases["unknown kind"] = {"hex": pack(guard, model, json.dumps(tree).encode())[GUARD_HEADER:].hex(), "form": "guard"}
    results = run_child(fmu_path, cases, tmp_path)
    assert not pwned.exists()
    assert len(results) == 2 * len(names) + 2
    for name, outcome in results.items():
        assert outcome["deserialize"] == "error", (name, outcome)
        assert outcome["usable_after"]
        log = "\n".join(outcome["log"])
        if name.startswith(("object", "enum")):
            assert "is not allowed in a state" in log, (name, log)
        elif name == "dunder field":
            assert "field name '__class__'" in log, log
        else:
            assert "unknown kind 'pickle'" in log, log


# -- 5. crafted states with a correct checksum: every value checked after it -------------------------
# The checksum is no secret: these bytes carry a correct SHA-256 and are refused for what they say.

NAN_BITS = {"$": "float", "bits": "7ff8000000000000"}


def _object_node(tree, class_name: str) -> dict:
    node = _find(tree, lambda n: n.get("$") == "object" and n.get("class") == class_name)
    assert node is not None, class_name
    return node


def _crafted(guard: bytes, model: str, payload: bytes, change) -> dict:
    tree = json.loads(payload)
    replaced = change(tree)
    body = json.dumps(tree if replaced is None else replaced)
    for depth in (100, 1000):  # nested text written out here: json.dumps would recurse as deep
        body = body.replace(f'"@deep {depth}"', _deep_tuple(depth))
    body = body.encode()
    return {"hex": pack(guard, model, body)[GUARD_HEADER:].hex(), "form": "guard"}


def _deep_tuple(depth: int) -> str:
    """The JSON text of a tuple nested `depth` deep."""
    return '{"$": "tuple", "items": [' * depth + "1" + "]}" * depth


def _set_field(class_name: str, name: str, value):
    def change(tree):
        _object_node(tree, class_name)["fields"][name] = value
    return change


def _attribute(name: str, value):
    def change(tree):
        tree["items"]["attributes"]["items"][name] = value
    return change


PLANT_CASES = {
    "max_substep 1e-12": (_set_field("truck_plant.settings.PlantSettings", "max_substep", 1e-12),
                          "parameter 'max_substep' = 1e-12 s is out of range"),
    "method name on a dataclass with __post_init__": (
        _set_field("truck_plant.road.RoadProfile", "height_and_slope", 1),
        "field 'height_and_slope' is an attribute of the class truck_plant.road.RoadProfile"),
    "a str for a project class": (_set_field("truck_plant.parameters.TruckDescription", "tyre", "x"),
                                  "a str where the field of truck_plant.parameters.TruckDescription is a "
                                  "MagicFormulaTyre"),
    "a max_substep of the model that is not the setting's": (
        _set_field("truck_plant.dynamics.TruckPlantModel", "max_substep", 1e-300),
        "the state's plant is not the one its parameter values configure"),
    "huge array dimension": (lambda tree: _find(tree, lambda n: n.get("$") == "ndarray").update(
        shape=[2 ** 40, 2 ** 40, 0], data=""), "shape [1099511627776, 1099511627776, 0]"),
}


def test_crafted_states_with_a_correct_checksum_are_refused(plant_fmu, plant_mid_run, tmp_path):
    """Out-of-range settings, unknown, method and missing fields, deep nesting, huge shapes, project
    objects as keys: each refused at fmi2DeSerializeFMUstate with its reason; the FMU usable after;
    a child process with a timeout, should a state be accepted and hang a step."""
    fmu_path, serialized, start_values, crafted = plant_fmu, plant_mid_run[0], PLANT_START, PLANT_CASES
    guard, model, _, payload = split(serialized)
    cases = {"start": start_values}
    for name, (change, _) in crafted.items():
        cases[name] = _crafted(guard, model, payload, change)
    results = run_child(fmu_path, cases, tmp_path, timeout=180)
    assert results.keys() == crafted.keys()
    for name, outcome in results.items():
        log = "\n".join(outcome["log"])
        assert outcome["deserialize"] == "error", (name, outcome)
        assert "fmi2DeSerializeFMUstate: refused:" in log and crafted[name][1] in log, (name, log)
        assert outcome["usable_after"]


def test_a_long_key_repeated_at_depth_is_refused_fast(plant_fmu, tmp_path):
    """A 200 000-character key at each of 70 levels (14 MB, within the size cap): refused by the
    depth cap without a path string per level (which took L * depth^2 / 2 bytes: 490 MB);
    a 100 000-character key at 300 levels (30 MB): refused by the size cap before it is parsed."""
    cases = {"start": PLANT_START,
             "within the size cap": {"nest_key": 200_000, "depth": 70, "form": "header", "model": "TruckPlant"},
             "beyond the size cap": {"nest_key": 100_000, "depth": 300, "form": "header", "model": "TruckPlant"}}
    results = run_child(plant_fmu, cases, tmp_path, timeout=180)
    reasons = {"within the size cap": "nested too deeply: values more than 64 deep",
               "beyond the size cap": "the state is 30010391 bytes, more than this FMU reads (16777216 bytes"}
    for name, outcome in results.items():
        log = "\n".join(outcome["log"])
        assert outcome["deserialize"] == "error" and reasons[name] in log, (name, log)
        assert len(log) < 2000, log  # the path in the message: short items, long ones elided
        assert outcome["seconds"] < 1.0, (name, outcome["seconds"])
        assert outcome["peak_growth_mb"] < 150, (name, outcome["peak_growth_mb"])
        assert outcome["usable_after"]


def test_decoding_checks_keys_shapes_and_generators_in_process():
    """fmu_state_format alone: what the FMU tests above do not reach."""
    sys.path.insert(0, str(ROOT / "fmu_src"))
    try:
        import fmu_state_format as F
    finally:
        sys.path.remove(str(ROOT / "fmu_src"))
    import truck_contact_forces.settings  # noqa: F401  (the allow-list looks in sys.modules only)
    packages = ("truck_contract", "truck_contact_forces", "truck_plant")

    def refused(tree, reason: str) -> None:
        with pytest.raises(F.StateFormatError) as info:
            F.decode_state(F.pack("M", json.dumps(tree).encode()), "M", packages)
        assert reason in str(info.value), str(info.value)

    refused({"$": "ndarray", "id": 0, "dtype": "<f8", "shape": [0] * 33, "data": "", "fortran": False,
             "writeable": True}, "at most 32 dimensions")
    refused({"$": "ndarray", "id": 0, "dtype": "|b1", "shape": [1], "data": "Ag==", "fortran": False,
             "writeable": True}, "bool data other than bytes 0 and 1")
    refused({"$": "numpy", "dtype": "|b1", "hex": "02"}, "a numpy bool of byte 2")
    refused({"$": "generator", "id": 0, "bit_generator": "PCG64", "state": {"$": "dict", "id": 1, "items": {
        "bit_generator": "PCG64", "has_uint32": 0, "uinteger": 0, "state": {"$": "dict", "id": 2, "items": {
            "state": {"$": "object", "class": "truck_contract.signals.Status", "id": 3, "fields": {}},
            "inc": 1}}}}}, "not a state of a PCG64 bit generator")
    refused({"$": "dict", "id": 0, "pairs": [[{"$": "list", "id": 1, "items": []}, 1]]},
            "a list as a dict key or set member")
    refused({"$": "object", "class": "truck_contact_forces.settings.ObserverSettings", "id": 0, "fields": {"__dict__": {}}}, "field name '__dict__'")
    with pytest.raises(F.StateFormatError, match="more than this FMU reads"):
        F.unpack(F.pack("M", b" " * (F.MAX_PAYLOAD + 1)), "M")
    # plain keys still come back: enum members, tuples, frozensets, floats
    from truck_contract.codes import Observer
    value = {(Observer.FIRST_ORDER, 1.5): frozenset({("a", None, b"x")}), Observer.SUPER_TWISTING: {1, -2}}
    assert F.decode_state(F.encode_state(value, "M", packages), "M", packages) == value
    # the path in a message: short items, a long key cut
    long_key = {"$": "dict", "id": 0, "items": {"k" * 10_000: {"$": "pickle"}}}
    with pytest.raises(F.StateFormatError) as info:
        F.decode_state(F.pack("M", json.dumps(long_key).encode()), "M", packages)
    assert len(str(info.value)) < 200 and "unknown kind 'pickle'" in str(info.value)


# -- what cannot be written ---------------------------------------------------------------------------

def test_a_value_that_is_not_data_cannot_be_serialised(tmp_path):
    """In the FMU's own module: a function, a foreign object or a numpy object array is an error
    naming where it is, not silently dropped (fmi2SerializeFMUstate then logs it: fmi2Error)."""
    sys.path.insert(0, str(ROOT / "fmu_src"))
    try:
        import fmu_state_format as F
    finally:
        sys.path.remove(str(ROOT / "fmu_src"))
    packages = ("truck_contract", "truck_contact_forces", "truck_plant")
    for value, where in [({"f": len}, "state['f']"), ({"a": [1, (2, lambda: 0)]}, "state['a'][1][1]"),
                         ({"p": Path("/")}, "state['p']"), ({"o": np.array([None])}, "state['o']"),
                         ({"c": 1j}, "state['c']")]:
        with pytest.raises(F.StateFormatError, match=r"cannot be saved|is code, not data") as info:
            F.encode_state(value, "M", packages)
        assert where in str(info.value)
    value = {"t": (1, 2.5, float("nan"), -float("inf"), -0.0), 3: {"x"}, (1, "a"): frozenset({2}), "b": b"\x00",
             "n": np.float64(2.5), "i": np.int32(-3), "a": np.arange(6.0).reshape(2, 3).T, "s": None}
    value["self"] = value["t"]
    back = F.decode_state(F.encode_state(value, "M", packages), "M", packages)
    assert back.keys() == value.keys() and type(back["t"]) is tuple and back["t"][2] != back["t"][2]
    assert back["t"][:2] == (1, 2.5) and back["t"][3] == -float("inf") and str(back["t"][4]) == "-0.0"
    assert back[3] == {"x"} and back[(1, "a")] == frozenset({2}) and back["b"] == b"\x00"
    assert type(back["n"]) is np.float64 and type(back["i"]) is np.int32 and back["i"] == -3
    np.testing.assert_array_equal(back["a"], value["a"])
    assert back["a"].flags.f_contiguous
