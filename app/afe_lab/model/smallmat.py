"""Products of small matrices and vectors for the compiled loop.

numba lowers ``a @ b`` to a BLAS call, whose fixed cost dominates for the 2×2 to 6×6
arrays of a robot arm; these plain loops are several times faster at that size.

The ``*_into`` forms write into ``out`` and allocate nothing (the step's kernel runs
without numba's reference counting, see :mod:`afe_lab.model.jit`); the short forms return a
new array, for code outside the step.
"""

from __future__ import annotations

import numpy as np

from .jit import njit, njit_leaf


@njit_leaf
def mv_into(a: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """out = a x (out must not alias x)."""
    r, c = a.shape
    for i in range(r):
        s = 0.0
        for j in range(c):
            s += a[i, j] * x[j]
        out[i] = s


@njit_leaf
def mtv_into(a: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """out = aᵀ x (out must not alias x)."""
    r, c = a.shape
    for j in range(c):
        out[j] = 0.0
    for i in range(r):
        xi = x[i]
        if xi != 0.0:
            for j in range(c):
                out[j] += a[i, j] * xi


@njit_leaf
def mm_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = a b."""
    r, k = a.shape
    c = b.shape[1]
    for i in range(r):
        for j in range(c):
            out[i, j] = 0.0
        for p in range(k):
            aip = a[i, p]
            if aip != 0.0:
                for j in range(c):
                    out[i, j] += aip * b[p, j]


@njit_leaf
def mtm_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = aᵀ b."""
    k, r = a.shape
    c = b.shape[1]
    for i in range(r):
        for j in range(c):
            out[i, j] = 0.0
    for p in range(k):
        for i in range(r):
            api = a[p, i]
            if api != 0.0:
                for j in range(c):
                    out[i, j] += api * b[p, j]


@njit_leaf
def mmt_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = a bᵀ."""
    r, k = a.shape
    c = b.shape[0]
    for i in range(r):
        for j in range(c):
            s = 0.0
            for p in range(k):
                s += a[i, p] * b[j, p]
            out[i, j] = s


@njit
def mv(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """a x."""
    out = np.empty(a.shape[0])
    mv_into(a, x, out)
    return out


@njit
def mtv(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """aᵀ x."""
    out = np.empty(a.shape[1])
    mtv_into(a, x, out)
    return out


@njit
def mm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a b."""
    out = np.empty((a.shape[0], b.shape[1]))
    mm_into(a, b, out)
    return out


@njit
def mtm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """aᵀ b."""
    out = np.empty((a.shape[1], b.shape[1]))
    mtm_into(a, b, out)
    return out


@njit
def mmt(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a bᵀ."""
    out = np.empty((a.shape[0], b.shape[0]))
    mmt_into(a, b, out)
    return out


@njit_leaf
def dot(a: np.ndarray, b: np.ndarray) -> float:
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit_leaf
def copy_into(src: np.ndarray, out: np.ndarray) -> None:
    """out[:] = src for 1-D arrays (a loop: slice assignment may allocate)."""
    for i in range(src.shape[0]):
        out[i] = src[i]
