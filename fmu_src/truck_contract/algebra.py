"""What the equations need beyond + - * /, for floats, numpy arrays and the C generator's symbols.

The estimator's equations run on floats in the Python FMU, on numpy arrays in studies, and are
traced through CasADi's symbolic type at build time to generate the native FMU's C
(`fmu_build/equations.py`). A Python `if` cannot branch on a symbol, so a choice the C must make
at run time is written with one of two functions:

- `select(condition, if_true, if_false)` for values (both already computed);
- `branch(condition, if_true, if_false)` for computations: `if_true` and `if_false` are
  functions of no argument. On a float condition only the one taken runs, as an `if` would;
  while tracing, both run and their results are selected element by element.

Results may be floats or (named) tuples of them, such as a filter's state. Traced, both sides of
a choice are evaluated, so each must be defined whatever the condition holds (no division by a
constant zero, no `math` call on a symbol: use this module's `sqrt`, `exp`, `fmax`, ...). The
generated C computes only the side a choice takes (`fmu_build/sx_c.py`), and gives what the float
gives, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

_CONCRETE = (bool, int, float, np.bool_, np.floating, np.integer)
_PLAIN = frozenset({bool, int, float})  # the float path's types, tested first: a set lookup is cheaper


def _elementwise(pick, if_true, if_false):
    if isinstance(if_true, tuple):
        values = [_elementwise(pick, a, b) for a, b in zip(if_true, if_false, strict=True)]
        return type(if_true)(*values) if hasattr(if_true, "_fields") else tuple(values)
    return pick(if_true, if_false)


def _symbolic_pick(condition):
    import casadi  # a symbolic condition: only while the C generator traces the equations

    def pick(a, b):
        # the same value on both sides (a field a branch leaves as it is): no choice to write
        if a is b or (type(a) is float and type(b) is float and a.hex() == b.hex()):
            return a
        return casadi.if_else(condition, a, b)
    return pick


def select(condition, if_true, if_false):
    """`if_true` where `condition` holds, else `if_false` (floats, arrays, symbols, or tuples of them)."""
    if condition is True:  # a comparison of floats: the float path, tested first
        return if_true
    if condition is False:
        return if_false
    if condition.__class__ in _PLAIN or isinstance(condition, _CONCRETE):
        return if_true if condition else if_false
    if isinstance(condition, np.ndarray):
        return _elementwise(lambda a, b: np.where(condition, a, b), if_true, if_false)
    return _elementwise(_symbolic_pick(condition), if_true, if_false)


def branch(condition, if_true, if_false):
    """`if_true()` if `condition` holds, else `if_false()`; on arrays or symbols both run, then `select`."""
    if condition is True:  # a comparison of floats: the float path, tested first
        return if_true()
    if condition is False:
        return if_false()
    if condition.__class__ in _PLAIN or isinstance(condition, _CONCRETE):
        return if_true() if condition else if_false()
    return select(condition, if_true(), if_false())


def flag(condition):
    """1.0 where `condition` holds, else 0.0: a condition kept in a state vector."""
    return select(condition, 1.0, 0.0)


def _concrete(value) -> bool:
    return value.__class__ in _PLAIN or isinstance(value, _CONCRETE)


def sqrt(v):
    if v.__class__ is float:  # the float path, tested first
        return _sqrt(v)
    return _sqrt(v) if _concrete(v) else np.sqrt(v)


def exp(v):
    if v.__class__ is float:
        return _exp(v)
    return _exp(v) if _concrete(v) else np.exp(v)


def sin_cos(angle):
    """(sin, cos) of a float with `math` (fast in the per-step path), else with numpy (arrays, symbols)."""
    if angle.__class__ is float or _concrete(angle):
        return _sin(angle), _cos(angle)
    return np.sin(angle), np.cos(angle)


_sqrt, _exp, _sin, _cos = math.sqrt, math.exp, math.sin, math.cos


def sign(v):
    """1, -1 or 0 as v is positive, negative or zero (or NaN)."""
    return select(v > 0.0, 1.0, select(v < 0.0, -1.0, 0.0))


def fmax(a, b):
    """Python's max(a, b): b if b > a, else a (so `a` when they compare equal or either is NaN)."""
    return select(b > a, b, a)


def fmin(a, b):
    """Python's min(a, b): b if b < a, else a."""
    return select(b < a, b, a)


def logical_and(a, b):
    """a and b, for conditions that may be symbols (Python's `and` needs a truth value)."""
    if (a is True or a is False) and (b is True or b is False):  # the float path, tested first
        return a and b
    if (a.__class__ in _PLAIN or isinstance(a, _CONCRETE)) and (b.__class__ in _PLAIN or isinstance(b, _CONCRETE)):
        return bool(a) and bool(b)
    import casadi
    return casadi.logic_and(a, b)


def logical_or(a, b):
    if (a is True or a is False) and (b is True or b is False):  # the float path, tested first
        return a or b
    if _concrete(a) and _concrete(b):
        return bool(a) or bool(b)
    import casadi
    return casadi.logic_or(a, b)


def logical_not(a):
    if a is True or a is False:  # the float path, tested first
        return not a
    if _concrete(a):
        return not a
    import casadi
    return casadi.logic_not(a)
