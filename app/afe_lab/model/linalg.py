"""Small dense linear algebra for the compiled loop: Cholesky and Gaussian solves and the
Jacobian pseudo-inverse J†, each in an allocation-free ``*_into`` form (temporaries from
the scratch array, :func:`~afe_lab.model.jit.take`) and an allocating form for code outside
the step.  Sizes are those of a robot arm (2 to 6), where plain loops beat LAPACK calls.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import c_view, njit, njit_kernel, njit_leaf, take
from .smallmat import mmt_into, mtv_into


@njit_leaf
def solve_spd_into(a: np.ndarray, b: np.ndarray, scratch: np.ndarray, x: np.ndarray) -> None:
    """x = a⁻¹ b by Cholesky (a symmetric positive definite, small; x must not alias b)."""
    n = b.shape[0]
    low, c = take(scratch, 0, n * n)
    low = c_view(low, (n, n))
    y, c = take(scratch, c, n)
    for i in range(n):
        for j in range(i + 1):
            s = a[i, j]
            for k in range(j):
                s -= low[i, k] * low[j, k]
            if i == j:
                low[i, i] = math.sqrt(s) if s > 0.0 else 1e-300
            else:
                low[i, j] = s / low[j, j]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= low[i, k] * y[k]
        y[i] = s / low[i, i]
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= low[k, i] * x[k]
        x[i] = s / low[i, i]


@njit
def solve_spd(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x = b by Cholesky, in a new array."""
    n = b.shape[0]
    x = np.empty(n)
    solve_spd_into(a, b, np.empty(n * n + n), x)
    return x


@njit_leaf
def solve_general_into(a: np.ndarray, b: np.ndarray, scratch: np.ndarray,
                       x: np.ndarray) -> bool:
    """x = a⁻¹ b by Gaussian elimination with partial pivoting; False (x = 0) if a is
    singular.  x must not alias b."""
    n = b.shape[0]
    aug, _ = take(scratch, 0, n * (n + 1))
    aug = c_view(aug, (n, n + 1))
    scale = 0.0
    for r in range(n):
        for c in range(n):
            aug[r, c] = a[r, c]
            if abs(a[r, c]) > scale:
                scale = abs(a[r, c])
        aug[r, n] = b[r]
    if scale == 0.0:
        for r in range(n):
            x[r] = 0.0
        return False
    for col in range(n):
        piv = col
        for r in range(col + 1, n):
            if abs(aug[r, col]) > abs(aug[piv, col]):
                piv = r
        if abs(aug[piv, col]) <= 1e-12 * scale:
            for r in range(n):
                x[r] = 0.0
            return False
        if piv != col:
            for c in range(n + 1):
                tmp = aug[col, c]
                aug[col, c] = aug[piv, c]
                aug[piv, c] = tmp
        for r in range(col + 1, n):
            fac = aug[r, col] / aug[col, col]
            if fac != 0.0:
                for c in range(col, n + 1):
                    aug[r, c] -= fac * aug[col, c]
    for r in range(n - 1, -1, -1):
        s = aug[r, n]
        for c in range(r + 1, n):
            s -= aug[r, c] * x[c]
        x[r] = s / aug[r, r]
    return True


@njit
def solve_general(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, bool]:
    """a x = b by Gaussian elimination, in a new array; (x, False) if singular."""
    n = b.shape[0]
    x = np.empty(n)
    ok = solve_general_into(a, b, np.empty(n * (n + 1)), x)
    return x, ok


@njit_kernel
def pinv_solve_into(jac: np.ndarray, b: np.ndarray, damping: float, scratch: np.ndarray,
                    x: np.ndarray) -> None:
    """x = J† b: exact for a square, regular J; minimum-norm Jᵀ(JJᵀ)⁻¹ b for a wide J;
    damped least squares Jᵀ(JJᵀ + λ²I)⁻¹ b at an exact singularity.  x must not alias b."""
    m, n = jac.shape
    if m == n and solve_general_into(jac, b, scratch, x):
        return
    jjt, c = take(scratch, 0, m * m)
    jjt = c_view(jjt, (m, m))
    y, c = take(scratch, c, m)
    rest = scratch[c:]
    mmt_into(jac, jac, jjt)
    lam2 = damping * damping if m == n else 0.0
    for i in range(m):
        jjt[i, i] += lam2
    if not solve_general_into(jjt, b, rest, y):
        for i in range(m):
            jjt[i, i] += max(damping * damping, 1e-12)
        solve_general_into(jjt, b, rest, y)
    mtv_into(jac, y, x)


@njit
def pinv_solve(jac: np.ndarray, b: np.ndarray, damping: float) -> np.ndarray:
    """:func:`pinv_solve_into`, in a new array."""
    m, n = jac.shape
    x = np.empty(n)
    pinv_solve_into(jac, b, damping, np.empty(m * m + m + max(m, n) * (max(m, n) + 1)), x)
    return x

