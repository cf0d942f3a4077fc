"""Where everything sits: the closed loop's state vector, its log columns and the size of
the scratch array the compiled step takes its temporaries from."""

from __future__ import annotations

from ..model.arrays import RobotArrays
from ..model.jit import njit_leaf
from ..model.kinematics import frames_size


@njit_leaf
def scratch_size(rb: RobotArrays, param_rows: int) -> int:
    """Floats of scratch enough for one evaluation of the closed loop's right-hand side
    (controller, plant, observers) of this robot with ``param_rows`` rows of Slotine–Li
    parameters; generous, the kernels need about a third of it.  :func:`~afe_lab.jit.take`
    raises if it is ever too small."""
    nj = rb[1].shape[0]
    n = rb[9].shape[1]
    m = rb[8].shape[0]
    big = nj + n + m + 3
    return 1024 + 4 * frames_size(rb) + 48 * big * big + 4 * param_rows * (nj + n)

