"""`dist/truck_j1939.dbc`: the CAN database of the estimator's inputs, written from the plant's J1939 table.

The one source is `truck_plant/j1939_profile.py` (the messages, signals, periods and
resolutions the plant's realistic sensors deliver); this module only prints it in the DBC
form that Vector CANdb++ and cantools read: 29-bit J1939 identifiers with the default
priority, PGN and source address (`VFrameFormat` J1939PG and `ProtocolType` J1939, as
cantools recognises them, plus the three fields as attributes), the transmission period as
`GenMsgCycleTime`, each signal's SPN as `SPN`, and comments saying where each definition
comes from. The build loads the file back with cantools (strict) and fails on any warning.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from . import BuildError
from .recipes import PLANT  # noqa: F401  (puts fmu_src on sys.path)

from truck_plant.j1939_profile import MESSAGES, J1939Message, J1939Signal  # noqa: E402

DBC_NAME = "truck_j1939.dbc"
RECEIVER = "ContactForceEstimator"
EXTENDED = 0x80000000  # DBC marks a 29-bit identifier with bit 31


def _number(value: float) -> str:
    """Shortest text that reads back as the same double (`repr`), without a needless `.0`."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


def _dbc_id(message: J1939Message) -> int:
    return message.frame_id | EXTENDED


def _signal_line(signal: J1939Signal) -> str:
    # @1+: little endian (J1939), unsigned (J1939 parameters carry their sign in the offset)
    return (f' SG_ {signal.name} : {signal.start_bit}|{signal.length}@1+ '
            f'({_number(signal.factor)},{_number(signal.offset)}) [{_number(signal.minimum)}|'
            f'{_number(signal.maximum)}] "{signal.unit}" {RECEIVER}')


def _signal_source(message: J1939Message, signal: J1939Signal) -> str:
    if signal.spn:
        return f"SPN {signal.spn}, SAE J1939-71 / J1939DA ({message.name}, PGN {message.pgn})"
    return f"project-specific (not J1939), proprietary-B PGN 0x{message.pgn:04X}"


def _quoted(text: str) -> str:
    if '"' in text:
        raise BuildError(f"a DBC comment cannot hold a double quote: {text!r}")
    return f'"{text}"'


def dbc_text() -> str:
    """The DBC file of `j1939_profile.MESSAGES`."""
    senders = list(dict.fromkeys(m.sender for m in MESSAGES))
    lines = ['VERSION ""', "", "", "NS_ :", "    NS_DESC_", "    CM_", "    BA_DEF_", "    BA_", "    VAL_",
             "    BA_DEF_DEF_", "", "BS_:", "", "BU_: " + " ".join(senders + [RECEIVER]), "", ""]
    for m in MESSAGES:
        lines.append(f"BO_ {_dbc_id(m)} {m.name}: 8 {m.sender}")
        lines.extend(_signal_line(s) for s in m.signals)
        lines.append("")
    lines.append("")
    lines.append("CM_ " + _quoted(
        "Signals of the truck tyre contact-force estimator (truck-contact-forces), written by python build_fmu.py "
        "from fmu_src/truck_plant/j1939_profile.py. Standard messages: SAE J1939-71 and the J1939 Digital Annex. "
        "Each message comment says where this project departs from J1939.") + ";")
    for m in MESSAGES:
        text = (f"{m.description}. PGN {m.pgn} (0x{m.pgn:04X}), default priority {m.priority}, "
                f"source address 0x{m.source_address:02X}, every {m.period * 1000:g} ms.")
        if m.note:
            text += " " + m.note
        lines.append(f"CM_ BO_ {_dbc_id(m)} {_quoted(text)};")
        for s in m.signals:
            lines.append(f"CM_ SG_ {_dbc_id(m)} {s.name} {_quoted(s.description + '. ' + _signal_source(m, s))};")
    lines += [
        'BA_DEF_  "ProtocolType" STRING ;',
        'BA_DEF_ BO_  "VFrameFormat" ENUM  "StandardCAN","ExtendedCAN","reserved","J1939PG";',
        'BA_DEF_ BO_  "GenMsgCycleTime" INT 0 65535;',
        'BA_DEF_ BO_  "J1939Priority" INT 0 7;',
        'BA_DEF_ BO_  "J1939PGN" INT 0 262143;',
        'BA_DEF_ BO_  "J1939SourceAddress" INT 0 255;',
        'BA_DEF_ SG_  "SPN" INT 0 524287;',
        'BA_DEF_DEF_  "ProtocolType" "J1939";',
        'BA_DEF_DEF_  "VFrameFormat" "J1939PG";',
        'BA_DEF_DEF_  "GenMsgCycleTime" 0;',
        'BA_DEF_DEF_  "J1939Priority" 6;',
        'BA_DEF_DEF_  "J1939PGN" 0;',
        'BA_DEF_DEF_  "J1939SourceAddress" 254;',
        'BA_DEF_DEF_  "SPN" 0;',
        'BA_ "ProtocolType" "J1939";',
    ]
    for m in MESSAGES:
        lines += [f'BA_ "VFrameFormat" BO_ {_dbc_id(m)} 3;',
                  f'BA_ "GenMsgCycleTime" BO_ {_dbc_id(m)} {round(m.period * 1000)};',
                  f'BA_ "J1939Priority" BO_ {_dbc_id(m)} {m.priority};',
                  f'BA_ "J1939PGN" BO_ {_dbc_id(m)} {m.pgn};',
                  f'BA_ "J1939SourceAddress" BO_ {_dbc_id(m)} {m.source_address};']
        lines += [f'BA_ "SPN" SG_ {_dbc_id(m)} {s.name} {s.spn};' for s in m.signals if s.spn]
    return "\n".join(lines) + "\n"


def check_database(path: Path) -> None:
    """Load `path` with cantools, strict, every warning an error; BuildError says what is wrong."""
    import cantools
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            database = cantools.database.load_file(str(path), database_format="dbc", strict=True)
    except Exception as exc:  # cantools raises its own errors, and warnings became errors
        raise BuildError(f"{path} does not load in cantools: {type(exc).__name__}: {exc}") from exc
    names = {m.name for m in database.messages}
    missing = sorted({m.name for m in MESSAGES} - names)
    if missing:
        raise BuildError(f"{path} lacks the messages {missing}")


def write_can_database(dist: Path) -> Path:
    """Write and check `dist/truck_j1939.dbc`."""
    dist.mkdir(parents=True, exist_ok=True)
    path = dist / DBC_NAME
    path.write_text(dbc_text(), encoding="ascii")
    check_database(path)
    return path
