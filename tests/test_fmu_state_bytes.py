"""The plant FMU's saved state (fmi2GetFMUstate, fmi2SerializeFMUstate and back): float64 values in
the layout of truck_plant/fmu_state.py, in the bytes of truck_contract/state_bytes.py, which the
estimators' state uses too (tests/test_estimator_state_bytes.py, where the estimators refuse the
plant's bytes).

- a state restores, in memory and from bytes, into an instance that ran elsewhere, and the plant
  continues bitwise alike: integrator, sensor frames and noise; the noise generator's state is in
  the bytes (another valid generator state gives other noise);
- the bytes are the format's: the FMU binary's header, the plant's magic, version, count and layout
  hash (not the estimators'), the values, the checksum;
- bytes that are not such a state are refused with the reason, in a child process: random, empty,
  cut, extended, bit-flipped, another version, layout or count, the estimator's state, a pickle that
  would run a command; and, under a correct checksum, values that are no state of the plant (NaN in
  the integrator, a generator word beyond 32 bits, parameters out of range, a vehicle that is not
  bundled). A NaN input is a state (the host set it; fmi2DoStep refuses it). The FMU is usable after;
- a state naming an unknown vehicle cannot be saved; a refusal is logged by the instance called only.
"""

from __future__ import annotations

import dataclasses
import math
import os
import pickle
import random
import subprocess
import sys

import numpy as np
import pytest

from harness.fmu_runner import FmuInstance, FmuLog, FmuRunError
from test_estimator_state_bytes import GUARD_HEADER, HEADER, crafted, deserialized_in_child, with_header
from test_fmu_in_host import drive_plant, start
from truck_contact_forces.fmu_state import LAYOUT as ESTIMATOR_LAYOUT
from truck_contract.state_vector import slots
from truck_plant.fmu_state import LAYOUT
from truck_plant.parameters import available_trucks
from truck_plant.plant import PlantState

PLANT_START = {"vehicle": "road_truck_18t", "sensor_profile": 2, "sensor_seed": 11, "road_class": 4,
               "initial_speed": 15.0}  # realistic sensors (noise, frames), ISO 8608 class D road


@pytest.fixture(scope="module")
def plant_mid_run(plant_fmu):
    """The plant's bytes after 50 steps, and the outputs of steps 50..89 from there."""
    fmu = FmuInstance(plant_fmu, "plant bytes")
    try:
        start(fmu, PLANT_START)
        drive_plant(fmu, 0, 50)
        state = fmu.call(fmu.slave.getFMUstate)
        serialized = bytes(fmu.call(fmu.slave.serializeFMUstate, state))
        assert bytes(fmu.call(fmu.slave.serializeFMUstate, state)) == serialized  # one state, one byte string
        ahead = drive_plant(fmu, 50, 90)
        fmu.call(fmu.slave.setFMUstate, state)  # in memory, in the instance that saved it
        again = drive_plant(fmu, 50, 90)
        fmu.call(fmu.slave.freeFMUstate, state)
    finally:
        fmu.close()
    np.testing.assert_array_equal(again, ahead)
    return serialized, ahead


def errors_since(fmu: FmuInstance, mark: int) -> str:
    """The error messages `fmu` logged since message `mark` of its log (instances may share one log)."""
    return "\n".join(message for instance, status, _, message in fmu.log.messages[mark:]
                     if status in ("error", "fatal") and instance == fmu.slave.instanceName)


# -- 1. a state restores and the plant continues bitwise --------------------------------------------

def test_a_state_continues_bitwise_in_another_instance(plant_fmu, plant_mid_run):
    serialized, ahead = plant_mid_run
    fmu = FmuInstance(plant_fmu, "plant from bytes")
    try:
        start(fmu, {**PLANT_START, "sensor_seed": 12})  # other noise: only the state can give the same
        other = drive_plant(fmu, 0, 40)
        state = fmu.call(fmu.slave.deSerializeFMUstate, serialized)
        fmu.call(fmu.slave.setFMUstate, state)
        assert bytes(fmu.call(fmu.slave.serializeFMUstate, fmu.call(fmu.slave.getFMUstate))) == serialized
        replay = drive_plant(fmu, 50, 90)
        fmu.call(fmu.slave.setFMUstate, state)  # one state, restored twice
        replay_again = drive_plant(fmu, 50, 90)
        assert not fmu.log.errors()
    finally:
        fmu.close()
    np.testing.assert_array_equal(replay, ahead)
    np.testing.assert_array_equal(replay_again, ahead)
    assert not np.array_equal(other, ahead)


def test_the_noise_generators_state_is_in_the_bytes(plant_fmu, plant_mid_run):
    """Another valid state of the generator (its last word one more) gives other noise from the same point."""
    serialized, ahead = plant_mid_run
    values = LAYOUT.unpack(serialized[GUARD_HEADER:])
    assert values[LAYOUT.slots.index("x.sensors.sent")] == 1.0
    word = LAYOUT.slots.index("x.sensors.noise.state[3]")
    assert 0 <= values[word] < 2 ** 32 and values[word] == int(values[word])

    def next_word(values, index_of):
        values[index_of("x.sensors.noise.state[3]")] = (values[word] + 1) % 2 ** 32
    fmu = FmuInstance(plant_fmu, "plant changed noise")
    try:
        start(fmu, PLANT_START)
        fmu.call(fmu.slave.setFMUstate, fmu.call(fmu.slave.deSerializeFMUstate, crafted(serialized, next_word, LAYOUT)))
        changed = drive_plant(fmu, 50, 90)
    finally:
        fmu.close()
    assert not np.array_equal(changed, ahead)


# -- 2. the bytes ------------------------------------------------------------------------------------

def test_the_bytes_are_the_plants_layout(plant_mid_run):
    serialized, _ = plant_mid_run
    assert serialized[:7] == b"TGSTATE" and serialized[7] == 4  # stepping (fmi2ExitInitializationMode done)
    magic, version, count, layout = HEADER.unpack_from(serialized, GUARD_HEADER)
    assert (magic, version, count, layout) == (b"TCFPLANT", LAYOUT.version, LAYOUT.value_count, LAYOUT.layout_hash)
    assert (magic, layout) != (ESTIMATOR_LAYOUT.magic, ESTIMATOR_LAYOUT.layout_hash)
    assert len(serialized) == GUARD_HEADER + HEADER.size + 8 * count + 8
    assert len(set(LAYOUT.slots)) == count
    values = dict(zip(LAYOUT.slots, LAYOUT.unpack(serialized[GUARD_HEADER:])))
    assert values["x.time"] == pytest.approx(0.5) and values["core_ready"] == 1.0  # 50 steps of 10 ms
    vehicle = next(name for name in LAYOUT.slots if name.startswith("value[vehicle]"))
    assert available_trucks()[int(values[vehicle])] == "road_truck_18t" and "road_truck_18t" in vehicle
    assert values["value[sensor_seed]"] == 11.0 and values["x.motion.v_x"] > 10.0
    assert all(unit for name, unit in slots(PlantState(), "x"))  # every entry of the plant's state has its unit


# -- 3. bytes that are no state ----------------------------------------------------------------------

class _Command:
    def __init__(self, command):
        self.command = command

    def __reduce__(self):
        return (os.system, (self.command,))


def test_the_pickle_payload_is_live(tmp_path):
    """The pickle case below is real: unpickling it (in a child process) runs the command."""
    control = tmp_path / "control"
    subprocess.run([sys.executable, "-c", "import pickle, sys; pickle.loads(bytes.fromhex(sys.argv[1]))",
                    pickle.dumps(_Command(f"touch {control}")).hex()], check=True, timeout=60)
    assert control.exists()


def set_values(**changes):
    def change(values, index_of):
        for name, value in changes.items():
            values[index_of(name)] = value
    return change


def damaged_cases(data: bytes, estimator_bytes: bytes, command: str) -> dict[str, tuple[bytes, str | None]]:
    """{case: (bytes, the reason the plant gives; None: a state it accepts)}."""
    rng = random.Random(2027)
    end = len(data)
    vehicle = next(name for name in LAYOUT.slots if name.startswith("value[vehicle]"))
    cases = {
        "random": (bytes(rng.getrandbits(8) for _ in range(end)), "not a state of the plant FMU"),
        "empty": (b"", "truncated: 0 bytes"),
        "the guard's header alone": (data[:GUARD_HEADER], "truncated: 0 bytes"),
        "a pickle that would run a command": (data[:GUARD_HEADER] + pickle.dumps(_Command(command)),
                                              "not a state of the plant FMU"),
        "the estimator's state": (estimator_bytes, "not a state of the plant FMU: the bytes start b'TCFFLAT1', "
                                                   "a state of the estimator FMUs"),
        "two state machine states at once": (data[:7] + bytes([3]) + data[8:], "state machine code 3"),
        "another version": (with_header(data, version=2), "state format version 2; this FMU reads version 1"),
        "another layout": (with_header(data, layout=LAYOUT.layout_hash ^ 1), "a state of another build of the plant"),
        "another count": (with_header(data, count=LAYOUT.value_count + 1), "a state of another build of the plant"),
        "extended": (data + b"\0", "truncated or extended"),
        "a NaN speed": (crafted(data, set_values(**{"x.motion.v_x": math.nan}), LAYOUT),
                        "a value that is not finite: x.motion.v_x = nan"),
        "an infinite start time": (crafted(data, set_values(start_time=math.inf), LAYOUT),
                                   "a value that is not finite: start_time = inf"),
        "a generator word of 2^32": (crafted(data, set_values(**{"x.sensors.noise.state[0]": 2.0 ** 32}), LAYOUT),
                                     "sensors.noise.state[0] = 4294967296.0, not a whole number in [0, 4294967296)"),
        "half a frame": (crafted(data, set_values(**{"x.sensors.frame.HRW": 1.5}), LAYOUT),
                         "sensors.frame.HRW = 1.5, not a whole number"),
        "core_ready 0.5": (crafted(data, set_values(core_ready=0.5), LAYOUT), "core_ready = 0.5, a flag that is not"),
        "a vehicle that is not bundled": (crafted(data, set_values(**{vehicle: 7.0}), LAYOUT),
                                          "vehicle = 7.0, not the index of one of the"),
        "max_substep 1e-12": (crafted(data, set_values(**{"value[max_substep]": 1e-12}), LAYOUT),
                              "parameters out of their ranges: parameter 'max_substep' = 1e-12 s is out of range"),
        "a seed of 1.5": (crafted(data, set_values(**{"value[sensor_seed]": 1.5}), LAYOUT),
                          "sensor_seed = 1.5, an Integer that is not a 32-bit integer"),
        "a NaN input": (crafted(data, set_values(**{"value[steering_cmd]": math.nan}), LAYOUT), None),
    }
    for cut in (GUARD_HEADER + 4, GUARD_HEADER + 20):
        cases[f"cut at {cut}"] = (data[:cut], "shorter than a state's header")
    for cut in (end // 2, end - 1):
        cases[f"cut at {cut}"] = (data[:cut], "truncated or extended")
    values_start = GUARD_HEADER + HEADER.size
    for position in [values_start, end - 9, end - 1] + rng.sample(range(values_start, end - 1), 5):
        flipped = bytearray(data)
        flipped[position] ^= 1 << rng.randrange(8)
        cases[f"bit flipped at {position}"] = (bytes(flipped), "checksum does not match")
    return cases


def test_bytes_that_are_no_state_are_refused_with_the_reason(plant_fmu, estimator_fmu, plant_mid_run, mining_truck,
                                                             tmp_path):
    data, _ = plant_mid_run
    estimator = FmuInstance(estimator_fmu, "estimator")
    try:
        start(estimator, dataclasses.asdict(mining_truck))
        estimator_bytes = bytes(estimator.call(estimator.slave.serializeFMUstate,
                                               estimator.call(estimator.slave.getFMUstate)))
    finally:
        estimator.close()
    pwned = tmp_path / "pwned"
    cases = damaged_cases(data, estimator_bytes, f"touch {pwned}")
    results = deserialized_in_child(plant_fmu, PLANT_START, data, {name: raw for name, (raw, _) in cases.items()},
                                    tmp_path)
    assert not pwned.exists(), "a state ran a command"
    for name, (outcome, log) in results.items():
        reason = cases[name][1]
        if reason is None:
            assert outcome == "accepted" and not log, (name, log)
            continue
        assert outcome == "refused", (name, log)
        assert any(reason in message and "fmi2DeSerializeFMUstate" in message for message in log), (name, log)


# -- 4. what cannot be saved, and whose refusal ------------------------------------------------------

def test_a_vehicle_that_is_not_bundled_cannot_be_saved(plant_fmu):
    fmu = FmuInstance(plant_fmu, "unknown vehicle")
    try:
        fmu.call(fmu.slave.setupExperiment, None, 0.0, None)
        fmu.call(fmu.slave.enterInitializationMode)
        fmu.set_values({"vehicle": "no_such_truck"})
        with pytest.raises(FmuRunError, match="fmi2GetFMUstate"):
            fmu.call(fmu.slave.getFMUstate)
        assert "vehicle 'no_such_truck' is none of the bundled trucks" in errors_since(fmu, 0)
    finally:
        fmu.close()


def test_a_refusal_is_logged_by_the_instance_called_only(plant_fmu, plant_mid_run):
    serialized, ahead = plant_mid_run
    log = FmuLog()
    a, b = FmuInstance(plant_fmu, "a", log), FmuInstance(plant_fmu, "b", log)
    try:
        start(a, PLANT_START)
        start(b, PLANT_START)
        b.call(b.slave.setFMUstate, b.call(b.slave.deSerializeFMUstate, serialized))
        mark = len(log.messages)
        with pytest.raises(FmuRunError, match="fmi2DeSerializeFMUstate"):
            a.call(a.slave.deSerializeFMUstate, serialized[:-1])
        assert "fmi2DeSerializeFMUstate: refused: " in errors_since(a, mark) and errors_since(b, mark) == ""
        from_b = drive_plant(b, 50, 90)
    finally:
        a.close()
        b.close()
    np.testing.assert_array_equal(from_b, ahead)
