"""The Kalman filter's prediction and scalar-measurement update, the one routine every filter of the
estimator uses (docs/method.md sections 4.5-4.7, 5.6-5.8); each filter states only its model. No FMI.

A covariance P of n states is kept as its upper triangle, row by row: P[0][0..n-1], P[1][1..n-1],
..., P[n-1][n-1], n (n + 1) / 2 floats (`packed_index`). Its lower triangle is the mirror of the
upper one, which is what a filter that computes the upper triangle and copies it below keeps, so
nothing is lost. A measurement z = H x + noise (noise variance R) with P H^T = `PH` and
s = H P H^T + R updates

    x = x + (PH / s) (z - H x),      P = P - (PH / s) PH^T,

with one division. The prediction over a step, x = F x and P = F P F^T + Q, takes F as its rows,
each the (column, coefficient) pairs of its non-zero entries in the order they are summed (a
coefficient 1.0 is no multiplication), and Q as (packed position, value) pairs: F P first (M),
then M F^T, each sum in the order of F's entries. Scalar arithmetic on floats (the Python FMU) or
symbols (the native FMU's C is generated from this code).
"""

from __future__ import annotations


def packed_index(n: int, i: int, j: int) -> int:
    """The position of P[i][j] (either triangle) in the packed upper triangle of an n x n matrix."""
    if i > j:
        i, j = j, i
    return i * n - (i * (i - 1)) // 2 + (j - i)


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


def kalman_scalar_update(x: tuple, P: tuple, PH, s, innovation) -> tuple[tuple, tuple]:
    """The update of a scalar measurement with P H^T = `PH` (n entries), H P H^T + R = `s` and the
    innovation z - H x: returns (x + gain innovation, P - gain PH^T), gain = PH / s, P packed (upper
    triangle row by row)."""
    inverse = 1.0 / s
    gains = [ph * inverse for ph in PH]
    rows, columns = upper_triangle(len(gains))
    return (tuple([value + gain * innovation for value, gain in zip(x, gains)]),
            tuple([p - gains[i] * PH[j] for p, i, j in zip(P, rows, columns)]))


def kalman_innovation(x: tuple, P: tuple, columns, index: tuple, H: tuple, z, noise_variance):
    """For the measurement z = sum_k H[k] x[index[k]] + noise of variance `noise_variance` (`columns` is
    `packed_columns(len(x))`): (P H^T, s = noise_variance + H P H^T, the innovation z - H x), each sum in
    the order of H."""
    PH = [_weighted_sum((weight, P[column[j]]) for j, weight in zip(index, H)) for column in columns]
    s = noise_variance
    for j, weight in zip(index, H):
        s += weight * PH[j]
    return PH, s, z - _weighted_sum((weight, x[j]) for j, weight in zip(index, H))


def kalman_scalar_measurement(x: tuple, P: tuple, columns, index: tuple, H: tuple, z, noise_variance
                              ) -> tuple[tuple, tuple]:
    """The update of the measurement z = sum_k H[k] x[index[k]] + noise of variance `noise_variance`;
    `columns` is `packed_columns(len(x))`. Returns the updated (x, P)."""
    return kalman_scalar_update(x, P, *kalman_innovation(x, P, columns, index, H, z, noise_variance))


def _weighted_sum(terms):
    """sum of coefficient * value over (coefficient, value) pairs, left to right; 1.0 multiplies nothing."""
    total = None
    for coefficient, value in terms:
        term = value if coefficient is ONE else coefficient * value
        total = term if total is None else total + term
    return 0.0 if total is None else total


ONE = 1.0  # the coefficient of an identity entry of F: taken as it is, not multiplied


def identity_row(i: int) -> tuple:
    """Row i of F for a state the prediction keeps (a random walk, a held value)."""
    return ((i, ONE),)


def kalman_predict(x: tuple, P: tuple, F: tuple, Q: tuple = (), moved: tuple | None = None) -> tuple[tuple, tuple]:
    """x = F x, P = F P F^T + Q over one step, P packed (upper triangle row by row); F its rows of
    (column, coefficient) pairs, Q its (packed position, value) pairs, added in their order (a position
    may come twice). `moved`: the predicted x when the model computes it itself (with its inputs), else
    F x. A row of F that is `identity_row` leaves its row of F P as P's, and an entry of F P F^T
    between two such rows is P's."""
    n = len(x)
    columns = packed_columns(n)
    kept = [len(row) == 1 and row[0][1] is ONE and row[0][0] == i for i, row in enumerate(F)]
    x_new = moved if moved is not None else tuple(
        [x[i] if kept[i] else _weighted_sum((c, x[j]) for j, c in row) for i, row in enumerate(F)])
    # M = F P, row by row: M[i][l] = sum_k F[i][k] P[k][l]
    M = [None if kept[i] else [_weighted_sum((c, P[columns[l][k]]) for k, c in row) for l in range(n)]
         for i, row in enumerate(F)]
    rows, cols = upper_triangle(n)
    P_new = []
    for position, (i, j) in enumerate(zip(rows, cols)):
        if kept[i] and kept[j]:
            value = P[position]
        elif kept[j]:  # (F P F^T)[i][j] = M[i][j] when row j of F is the identity's
            value = M[i][j]
        elif kept[i]:  # = (F P)[j][i] by symmetry
            value = M[j][i]
        else:
            value = _weighted_sum((c, M[i][l]) for l, c in F[j])
        P_new.append(value)
    for position, value in Q:
        P_new[position] = P_new[position] + value
    return x_new, tuple(P_new)
