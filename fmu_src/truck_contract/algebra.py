"""What the equations need beyond + - * /, for floats, numpy arrays and the C generator's symbols.

The estimator's equations run on floats in the Python FMU, on numpy arrays in studies, and are
traced through CasADi's symbolic type at build time to generate the native FMU's C
(`fmu_build/equations.py`). A Python `if` cannot branch on a symbol: a branch the C must take at
run time is written `select(condition, if_true, if_false)`. Both branches are evaluated, so
each must be defined whatever the condition (no `math.sqrt` of a negative in the branch not
taken). In the generated C a selected -0.0 becomes +0.0; nothing else differs from the float.
"""

from __future__ import annotations

import numpy as np


def select(condition, if_true, if_false):
    """`if_true` where `condition` holds, else `if_false`."""
    if isinstance(condition, (bool, np.bool_)):
        return if_true if condition else if_false
    if isinstance(condition, np.ndarray):
        return np.where(condition, if_true, if_false)
    import casadi  # a symbolic condition: only while the C generator traces the equations
    return casadi.if_else(condition, if_true, if_false)
