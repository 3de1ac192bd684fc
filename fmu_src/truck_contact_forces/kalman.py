"""The scalar-measurement update of a Kalman filter whose covariance is a full symmetric matrix
(docs/method.md sections 4.6 and 4.7: the yaw filter and the wheel and tyre filters). No FMI.

A covariance P of n states is kept as its upper triangle, row by row: P[0][0..n-1], P[1][1..n-1],
..., P[n-1][n-1], n (n + 1) / 2 floats (`packed_index`). Its lower triangle is the mirror of the
upper one, which is what a filter that computes the upper triangle and copies it below keeps, so
nothing is lost. A measurement z = H x + noise (noise variance R) with P H^T = `PH` and
s = H P H^T + R updates

    x = x + (PH / s) (z - H x),      P = P - (PH / s) PH^T,

with one division. Scalar arithmetic on floats (the Python FMU) or symbols (the native FMU's C is
generated from this code).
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


def kalman_scalar_measurement(x: tuple, P: tuple, columns, index: tuple, H: tuple, z, noise_variance
                              ) -> tuple[tuple, tuple]:
    """The update of the measurement z = sum_k H[k] x[index[k]] + noise of variance `noise_variance`;
    `columns` is `packed_columns(len(x))`. Returns the updated (x, P)."""
    PH = [0.0] * len(x)
    predicted = 0.0
    for j, weight in zip(index, H):
        predicted += weight * x[j]
        PH = [ph + P[position] * weight for ph, position in zip(PH, columns[j])]
    s = noise_variance
    for j, weight in zip(index, H):
        s += weight * PH[j]
    return kalman_scalar_update(x, P, PH, s, z - predicted)
