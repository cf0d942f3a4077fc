"""``c_view``: a contiguous 1-D array seen as a C-ordered n-D array, inside compiled code
(the kernel's replacement for ``reshape``, whose C helper LLVM cannot inline)."""

from __future__ import annotations

import numpy as np
import pytest

from afe_lab.model.jit import JIT_ENABLED, c_view, c_view_python, njit_kernel, take


@njit_kernel
def _views_of_scratch(scratch: np.ndarray, rows: int) -> tuple[float, float, int, int, int]:
    a, c = take(scratch, 0, rows * 3)
    m = c_view(a, (rows, 3))  # a run-time and a literal dimension
    b, c = take(scratch, c, 2 * rows * 4)
    t = c_view(b, (2, rows, 4))
    m[1, 2] = -1.0  # writes reach the buffer: a view, not a copy
    t[1, rows - 1, 3] = -2.0
    return m[rows - 1, 0], t[0, 1, 2], m.strides[0], t.strides[0], t.strides[1]


@njit_kernel
def _wrong_shape(scratch: np.ndarray) -> float:
    m = c_view(scratch[:6], (4, 2))
    return m[0, 0]


@njit_kernel
def _strided(scratch: np.ndarray) -> float:
    m = c_view(scratch[::2], (2, 3))
    return m[0, 0]


def test_a_view_has_the_values_strides_and_memory_of_reshape() -> None:
    rows = 5
    scratch = np.arange(60.0)
    expect_m = scratch[:15].reshape(rows, 3).copy()
    expect_t = scratch[15:55].reshape(2, rows, 4).copy()
    last_row_first, t012, m_stride, t_stride0, t_stride1 = _views_of_scratch(scratch, rows)
    assert last_row_first == expect_m[rows - 1, 0]
    assert t012 == expect_t[0, 1, 2]
    assert (m_stride, t_stride0, t_stride1) == (3 * 8, rows * 4 * 8, 4 * 8)
    assert scratch[1 * 3 + 2] == -1.0
    assert scratch[15 + 1 * rows * 4 + (rows - 1) * 4 + 3] == -2.0
    untouched = np.delete(np.arange(60.0), [5, 15 + 20 + 16 + 3])
    assert np.array_equal(np.delete(scratch, [5, 15 + 20 + 16 + 3]), untouched)


def test_a_shape_that_does_not_hold_the_elements_raises() -> None:
    with pytest.raises(ValueError):
        _wrong_shape(np.zeros(10))
    with pytest.raises(ValueError):  # the Python body (AFE_LAB_NO_JIT) raises as well
        c_view_python(np.zeros(6), (4, 2))
    view = c_view_python(np.arange(6.0), (2, 3))
    assert view.base is not None and view[1, 2] == 5.0 and view.flags.c_contiguous


@pytest.mark.skipif(not JIT_ENABLED, reason="a typing check of compiled code")
def test_only_a_contiguous_array_is_viewed() -> None:
    from numba.core.errors import TypingError

    with pytest.raises(TypingError):
        _strided(np.zeros(12))
