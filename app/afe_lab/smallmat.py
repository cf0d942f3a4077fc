"""Products of small matrices and vectors for the compiled loop.

numba lowers ``a @ b`` to a BLAS call, whose fixed cost dominates for the 2×2 to 6×6
arrays of a robot arm; these plain loops are several times faster at that size.
"""

from __future__ import annotations

import numpy as np

from .jit import njit_leaf


@njit_leaf
def mv(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """a x."""
    r, c = a.shape
    out = np.zeros(r)
    for i in range(r):
        s = 0.0
        for j in range(c):
            s += a[i, j] * x[j]
        out[i] = s
    return out


@njit_leaf
def mtv(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """aᵀ x."""
    r, c = a.shape
    out = np.zeros(c)
    for i in range(r):
        xi = x[i]
        if xi != 0.0:
            for j in range(c):
                out[j] += a[i, j] * xi
    return out


@njit_leaf
def mm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a b."""
    r, k = a.shape
    c = b.shape[1]
    out = np.zeros((r, c))
    for i in range(r):
        for p in range(k):
            aip = a[i, p]
            if aip != 0.0:
                for j in range(c):
                    out[i, j] += aip * b[p, j]
    return out


@njit_leaf
def mtm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """aᵀ b."""
    k, r = a.shape
    c = b.shape[1]
    out = np.zeros((r, c))
    for p in range(k):
        for i in range(r):
            api = a[p, i]
            if api != 0.0:
                for j in range(c):
                    out[i, j] += api * b[p, j]
    return out


@njit_leaf
def mmt(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a bᵀ."""
    r, k = a.shape
    c = b.shape[0]
    out = np.zeros((r, c))
    for i in range(r):
        for j in range(c):
            s = 0.0
            for p in range(k):
                s += a[i, p] * b[j, p]
            out[i, j] = s
    return out


@njit_leaf
def dot(a: np.ndarray, b: np.ndarray) -> float:
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s
