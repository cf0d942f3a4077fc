"""Linear algebra on small lists of floats (n ≤ 6), for the inner loop.

For 2×2 to 6×6 matrices a numpy call costs 1–6 µs of call overhead, more than the
arithmetic; these loops cost a fraction of that.  Matrices are lists of rows.
"""

from __future__ import annotations

Matrix = list[list[float]]
Vector = list[float]


def matvec(a: Matrix, x: Vector) -> Vector:
    """a x."""
    return [sum(aij * xj for aij, xj in zip(row, x, strict=True)) for row in a]


def tmatvec(a: Matrix, y: Vector) -> Vector:
    """aᵀ y."""
    n = len(a[0])
    out = [0.0] * n
    for row, yi in zip(a, y, strict=True):
        if yi != 0.0:
            for j in range(n):
                out[j] += row[j] * yi
    return out


def solve(a: Matrix, b: Vector) -> Vector | None:
    """x with a x = b for square a, by Gaussian elimination with partial pivoting.

    Returns None when a is singular to working precision (relative pivot < 1e-12).
    """
    n = len(b)
    if n == 2:
        (a00, a01), (a10, a11) = a
        det = a00 * a11 - a01 * a10
        scale = max(abs(a00), abs(a01), abs(a10), abs(a11))
        if scale == 0.0 or abs(det) <= 1e-12 * scale * scale:
            return None
        return [(a11 * b[0] - a01 * b[1]) / det, (a00 * b[1] - a10 * b[0]) / det]
    m = [list(row) + [bi] for row, bi in zip(a, b, strict=True)]
    scale = max(abs(v) for row in a for v in row)
    if scale == 0.0:
        return None
    for col in range(n):
        pivot = max(range(col, n), key=lambda r: abs(m[r][col]))
        if abs(m[pivot][col]) <= 1e-12 * scale:
            return None
        m[col], m[pivot] = m[pivot], m[col]
        pr = m[col]
        for r in range(col + 1, n):
            f = m[r][col] / pr[col]
            if f != 0.0:
                row = m[r]
                for c in range(col, n + 1):
                    row[c] -= f * pr[c]
    x = [0.0] * n
    for r in range(n - 1, -1, -1):
        s = m[r][n] - sum(m[r][c] * x[c] for c in range(r + 1, n))
        x[r] = s / m[r][r]
    return x


def damped_pinv_solve(a: Matrix, b: Vector, damping: float) -> Vector:
    """x = aᵀ (a aᵀ + λ² I)⁻¹ b: the damped least-squares inverse (λ = ``damping``)."""
    rows = len(a)
    aat = [[sum(a[i][k] * a[j][k] for k in range(len(a[0]))) for j in range(rows)]
           for i in range(rows)]
    for i in range(rows):
        aat[i][i] += damping * damping
    y = solve(aat, b)
    if y is None:  # only if damping == 0 and a is rank deficient
        y = [0.0] * rows
    return tmatvec(a, y)


def pinv_solve(a: Matrix, b: Vector, damping: float = 1e-6) -> Vector:
    """J† b: the exact inverse for a square, well-conditioned a; the minimum-norm
    right inverse aᵀ(a aᵀ)⁻¹ for a wide one; damped least squares where singular."""
    if len(a) == len(a[0]):
        x = solve(a, b)
        if x is not None:
            return x
        return damped_pinv_solve(a, b, damping)
    return damped_pinv_solve(a, b, 0.0 if damping == 0.0 else damping * 1e-3)
