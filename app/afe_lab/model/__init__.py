"""The robot model, the lowest layer: the pinocchio model of a URDF (:mod:`.robot`) and
the same quantities compiled for the inner loop — the model's arrays (:mod:`.arrays`),
kinematics p, J, J̇ (:mod:`.kinematics`), Newton–Euler M, C q̇ + g and the Slotine–Li
torques (:mod:`.rnea`), small linear algebra (:mod:`.linalg`, :mod:`.smallmat`) and the
numba compilation itself (:mod:`.jit`)."""
