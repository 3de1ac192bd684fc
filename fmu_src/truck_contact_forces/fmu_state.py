"""The estimator FMUs' saved state: one layout for the Python and the native FMU. No FMI.

What `fmi2SerializeFMUstate` writes for ContactForceEstimator and ContactForceEstimatorNative
alike, so that a state saved by one restores in the other (docs/method.md section 6.3), in the
bytes of `truck_contract.state_bytes` (magic b"TCFFLAT1"). The values, in the order of
`LAYOUT.slots`: time [s], every variable by value reference (Integer and Boolean as numbers),
dirty, core_ready (0 or 1), committed_status, committed_bad_inputs (a bit per input), the
estimator's state (`ContactForceEstimator.get_state`: taken, t_last, the state vector after the
last sample and before it, `estimator.EstimatorState`). Every value is finite.
"""

from __future__ import annotations

from truck_contract.state_bytes import StateLayout
from truck_contract.state_vector import slots as state_slots

from .estimator import EstimatorState
from .interface import estimator_variables

VERSION = 1
FLAGS = ("dirty", "core_ready", "committed_status", "committed_bad_inputs")


def _slots() -> tuple[str, ...]:
    names = ["time"] + [f"value[{v.name}]" for v in estimator_variables()] + list(FLAGS) + ["taken", "t_last"]
    vector = [name for name, _ in state_slots(EstimatorState(), "x")]
    return tuple(names + vector + ["before" + name[1:] for name in vector])


LAYOUT = StateLayout("the estimator FMUs", VERSION, _slots())
