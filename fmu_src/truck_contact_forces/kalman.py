"""The Kalman filter's prediction and scalar-measurement update, the one routine every filter of the
estimator uses (docs/method.md sections 4.5-4.7, 5.6-5.8); each filter states only its model. No FMI.

A covariance P of n states is kept as its upper triangle, row by row: P[0][0..n-1], P[1][1..n-1],
..., P[n-1][n-1], n (n + 1) / 2 floats (`packed_index`). Its lower triangle is the mirror of the
upper one, which is what a filter that computes the upper triangle and copies it below keeps, so
nothing is lost. A measurement z = H x + noise (noise variance R) with P H^T = `PH` and
s = H P H^T + R updates

    x = x + (PH / s) (z - H x),      P = P - (PH / s) PH^T,

with one division. The prediction over a step, x = F x and P = F P F^T + Q, takes F as its shape
(`TransitionShape`: the non-zero entries of the rows that move, made once per model) and the
coefficients of the step (ONE, a 1, is no multiplication), and Q as its values at positions the shape names:
F P first, then (F P) F^T, each sum in the order of F's entries. Scalar arithmetic on floats (the Python FMU) or
symbols (the native FMU's C is generated from this code).
"""

from __future__ import annotations

import functools

from truck_contract.algebra import fmax, fmin


def packed_index(n: int, i: int, j: int) -> int:
    """The position of P[i][j] (either triangle) in the packed upper triangle of an n x n matrix."""
    if i > j:
        i, j = j, i
    return i * n - (i * (i - 1)) // 2 + (j - i)


@functools.lru_cache(maxsize=None)
def packed_columns(n: int) -> tuple[tuple[int, ...], ...]:
    """For each column j, the positions of P[0][j], ..., P[n-1][j] in the packed upper triangle."""
    return tuple(tuple(packed_index(n, i, j) for i in range(n)) for j in range(n))


def upper_triangle(n: int) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The row and the column of each entry of the packed upper triangle of an n x n matrix."""
    if n not in _UPPER_TRIANGLES:
        pairs = [(i, j) for i in range(n) for j in range(i, n)]
        _UPPER_TRIANGLES[n] = (tuple(i for i, _ in pairs), tuple(j for _, j in pairs))
    return _UPPER_TRIANGLES[n]


_UPPER_TRIANGLES: dict[int, tuple[tuple[int, ...], tuple[int, ...]]] = {}


class Measurement:
    """A scalar measurement z = sum_k H[k] x[index[k]] + noise of a filter of n states: which states it
    reads (`index`) and which of its weights are 1 (`ones`, positions in `index`; the weights hold ONE
    there). Made once per model; its innovation is straight-line Python written from it."""

    def __init__(self, n: int, index: tuple[int, ...], ones: tuple[int, ...] = ()) -> None:
        self.n, self.index = n, tuple(index)
        self.innovation = _compiled_innovation(n, self.index, tuple(t in ones for t in range(len(self.index))))


def kalman_innovation(x: tuple, P: tuple, measurement: Measurement, H: tuple, z, noise_variance):
    """(P H^T, s = noise_variance + H P H^T, the innovation z - H x) of `measurement` with the weights H at
    this step, each sum in the order of H."""
    return measurement.innovation(x, P, H, z, noise_variance)


def kalman_scalar_update(x: tuple, P: tuple, PH, s, innovation) -> tuple[tuple, tuple]:
    """The update of a scalar measurement with P H^T = `PH` (n entries), H P H^T + R = `s` and the
    innovation z - H x: returns (x + gain innovation, P - gain PH^T), gain = PH / s, P packed (upper
    triangle row by row)."""
    update = _UPDATES.get(len(x))
    if update is None:
        update = _UPDATES[len(x)] = _compiled_update(len(x))
    return update(x, P, PH, s, innovation)


def innovation_fit(fit, innovation, variance, elapsed, window):
    """A filter's check of its own model (docs/method.md 4.7, 5.8): the exponential mean over `window` [s] of the
    normalised innovation squared, innovation^2 / variance with `variance` the innovation's predicted variance
    at the noises as set, `elapsed` [s] after the last measurement. It is 1 on average where the model and its
    noises are the measurements'."""
    weight = fmin(elapsed / window, 1.0)
    return fit + weight * ((innovation * innovation) / variance - fit)


def fit_scale(fit):
    """How many times its noise a filter that checks its model takes (`innovation_fit`) [-]: the mean normalised
    innovation squared where it is over 1, 1 otherwise."""
    return fmax(fit, 1.0)


def kalman_scalar_measurement(x: tuple, P: tuple, measurement: Measurement, H: tuple, z, noise_variance
                              ) -> tuple[tuple, tuple]:
    """The update of `measurement` z with the weights H and the noise variance `noise_variance`: the
    updated (x, P)."""
    return kalman_scalar_update(x, P, *measurement.innovation(x, P, H, z, noise_variance))


# The update and the innovation as straight-line Python, written once per size and measurement: the same
# sums in the same order as the loops they stand for, without the loops' cost at every step.

_UPDATES: dict = {}


def _compiled_update(n: int):
    rows, columns = upper_triangle(n)
    lines = ["def update(x, P, PH, s, innovation):", "    inverse = 1.0 / s",
             f"    {', '.join(f'ph{i}' for i in range(n))}, = PH"]
    lines += [f"    g{i} = ph{i} * inverse" for i in range(n)]
    lines.append("    return ((" + ", ".join(f"x[{i}] + g{i} * innovation" for i in range(n)) + ",), (" +
                 ", ".join(f"P[{k}] - g{i} * ph{j}" for k, (i, j) in enumerate(zip(rows, columns))) + ",))")
    return _function(lines, "update")


def _compiled_innovation(n: int, index: tuple, ones: tuple):
    columns = packed_columns(n)
    weighted = lambda t, value: value if ones[t] else f"(h{t} * {value})"  # noqa: E731
    lines = ["def innovation(x, P, H, z, noise_variance):",
             f"    {', '.join(f'h{t}' if not ones[t] else '_' for t in range(len(index)))}, = H"]
    for i in range(n):
        lines.append(f"    ph{i} = " + " + ".join(weighted(t, f"P[{columns[i][j]}]") for t, j in enumerate(index)))
    lines.append("    s = " + " + ".join(["noise_variance"] + [weighted(t, f"ph{j}") for t, j in enumerate(index)]))
    lines.append("    return [" + ", ".join(f"ph{i}" for i in range(n)) + "], s, z - ("
                 + " + ".join(weighted(t, f"x[{j}]") for t, j in enumerate(index)) + ")")
    return _function(lines, "innovation")


def _function(lines: list[str], name: str):
    namespace = {}
    exec("\n".join(lines), namespace)  # noqa: S102 (code written here from sizes and indices, no input)
    return namespace[name]


ONE = 1.0  # the coefficient of an identity entry of F: taken as it is, not multiplied


class TransitionShape:
    """Which entries of a model's F are not zero: `moving` maps each row that is not the identity's to its
    columns, in the order their terms are summed; every other row keeps its state (a random walk, a held
    value). Made once per model; `kalman_predict` takes it with the coefficients of each step. It also
    holds the plan of the sums F P F^T takes, so that only the entries it needs are computed."""

    def __init__(self, n: int, moving: dict[int, tuple[int, ...]], ones: tuple[tuple[int, int], ...] = (),
                 noise: tuple[int, ...] = ()) -> None:
        """`ones`: the (row, column) entries that are 1 (taken as they are; the coefficients hold ONE there);
        `noise`: the packed positions of the entries of Q, in the order the prediction adds them (a position
        may come twice)."""
        self.n, self.rows, self.noise = n, tuple(sorted(moving)), tuple(noise)
        self.columns = tuple(tuple(moving[i]) for i in self.rows)
        row_of = {i: r for r, i in enumerate(self.rows)}
        positions = packed_columns(n)
        needed = {r: set() for r in range(len(self.rows))}
        plan = []
        for position, (i, j) in enumerate(zip(*upper_triangle(n))):
            if i not in row_of and j not in row_of:
                plan.append((0, position, 0, ()))
            elif j not in row_of:  # (F P F^T)[i][j] = (F P)[i][j]
                needed[row_of[i]].add(j)
                plan.append((1, row_of[i], j, ()))
            elif i not in row_of:  # = (F P)[j][i], by symmetry
                needed[row_of[j]].add(i)
                plan.append((1, row_of[j], i, ()))
            else:  # sum over row j of F of (F P)[i][l]
                needed[row_of[i]].update(self.columns[row_of[j]])
                plan.append((2, row_of[i], row_of[j], self.columns[row_of[j]]))
        self.plan = tuple(plan)
        # (F P)[i][l] = sum over row i of F of P[k][l]: the positions of those P[k][l]
        self.products = tuple(tuple((l, tuple(positions[l][k] for k in self.columns[r])) for l in sorted(needed[r]))
                              for r in range(len(self.rows)))
        # the prediction as straight-line Python, written once from the plan: each step is its sums, no loop
        self.predict = _compile(self, tuple((i, k) in ones for i, columns in zip(self.rows, self.columns)
                                            for k in columns))


def _sum(terms: list[str]) -> str:
    return " + ".join(terms) if terms else "0.0"


def _compile(shape: TransitionShape, ones: tuple[bool, ...]):
    flags, position = [], 0
    for columns in shape.columns:
        flags.append(ones[position:position + len(columns)])
        position += len(columns)

    def term(r: int, t: int, value: str) -> str:
        return value if flags[r][t] else f"(c{r}_{t} * {value})"

    lines = ["def predict(x, P, c, Q, moved):"]
    for r, columns in enumerate(shape.columns):  # each coefficient read once
        names = [f"c{r}_{t}" if not flags[r][t] else "_" for t in range(len(columns))]
        lines.append(f"    {', '.join(names)}, = c[{r}]")
    lines += ["    if moved is None:", "        x_new = list(x)"]
    for r, (i, columns) in enumerate(zip(shape.rows, shape.columns)):
        lines.append(f"        x_new[{i}] = " + _sum([term(r, t, f"x[{k}]") for t, k in enumerate(columns)]))
    lines.append("        moved = tuple(x_new)")
    for r, products in enumerate(shape.products):  # F P: fp_<row>_<column>
        for l, positions in products:
            lines.append(f"    fp_{r}_{l} = " + _sum([term(r, t, f"P[{k}]") for t, k in enumerate(positions)]))
    entries = []
    for kind, a, b, columns in shape.plan:
        if kind == 0:
            entries.append(f"P[{a}]")
        elif kind == 1:
            entries.append(f"fp_{a}_{b}")
        else:
            entries.append(_sum([term(b, t, f"fp_{a}_{l}") for t, l in enumerate(columns)]))
    for t, position in enumerate(shape.noise):  # + Q, in its order
        entries[position] = f"{entries[position]} + Q[{t}]"
    lines.append("    return moved, (" + ", ".join(entries) + ",)")
    namespace = {}
    exec("\n".join(lines), namespace)  # noqa: S102 (code written here from the shape's plan, no input)
    return namespace["predict"]


def kalman_predict(x: tuple, P: tuple, shape: TransitionShape, coefficients: tuple, Q: tuple = (),
                   moved: tuple | None = None) -> tuple[tuple, tuple]:
    """x = F x, P = F P F^T + Q over one step, P packed (upper triangle row by row): F of `shape`, its
    moving rows' coefficients `coefficients` (in the order of `shape`'s columns; ONE for a 1), Q the values
    at `shape.noise`'s positions, added in that order. `moved`: the
    predicted x when the model computes it itself (with its inputs), else F x. F P first, then
    (F P) F^T, each sum in the order of F's entries (`TransitionShape.predict`)."""
    return shape.predict(x, P, coefficients, Q, moved)
