"""dist/truck_j1939.dbc: written by the build from the plant's J1939 table, loads in cantools without a warning."""

from __future__ import annotations

import warnings

import cantools
import pytest

from fmu_build.can_database import DBC_NAME, write_can_database
from truck_plant.j1939_profile import MESSAGES


@pytest.fixture(scope="module")
def dbc(tmp_path_factory):
    return write_can_database(tmp_path_factory.mktemp("dbc"))


def test_loads_strict_without_warnings(dbc):
    assert dbc.name == DBC_NAME
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        database = cantools.database.load_file(str(dbc), strict=True)
    assert [m.name for m in database.messages] == [m.name for m in MESSAGES]


def test_agrees_with_the_plant_table(dbc):
    database = cantools.database.load_file(str(dbc))
    for message in MESSAGES:
        loaded = database.get_message_by_name(message.name)
        assert loaded.frame_id == message.frame_id and loaded.is_extended_frame
        assert loaded.protocol == "j1939"
        assert loaded.cycle_time == round(message.period * 1000)
        assert loaded.dbc.attributes["J1939PGN"].value == message.pgn
        assert loaded.dbc.attributes["J1939Priority"].value == message.priority
        assert loaded.dbc.attributes["J1939SourceAddress"].value == message.source_address
        assert loaded.comment and ("J1939" in loaded.comment)
        for signal in message.signals:
            got = loaded.get_signal_by_name(signal.name)
            assert (got.start, got.length, got.byte_order, got.is_signed) == \
                   (signal.start_bit, signal.length, "little_endian", False)
            assert (got.scale, got.offset, got.minimum, got.maximum, got.unit) == \
                   (signal.factor, signal.offset, signal.minimum, signal.maximum, signal.unit)
            assert got.comment
            if signal.spn:
                assert got.spn == signal.spn


def test_a_frame_decodes_to_the_plant_grid(dbc):
    database = cantools.database.load_file(str(dbc))
    vdc2 = next(m for m in MESSAGES if m.name == "VDC2")
    raw = {s.name: s.raw(0.1) for s in vdc2.signals}
    data = database.get_message_by_name("VDC2").encode(raw, scaling=False)
    decoded = database.decode_message(vdc2.frame_id, data)
    assert decoded["SteerWheelAngle"] == vdc2.signal("SteerWheelAngle").quantise(0.1)
    assert decoded["YawRate"] == vdc2.signal("YawRate").quantise(0.1)
