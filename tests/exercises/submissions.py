"""What the exercise tests grade: the reference solutions (kept here, never shipped)
and broken submissions written as files, as a student would hand them in."""

from __future__ import annotations

import textwrap
from pathlib import Path

SOLUTIONS = Path(__file__).resolve().parent / "solutions"
#: exercise name → its reference solution's file
SOLUTION_FILES = {
    "afe-update": SOLUTIONS / "afe_update.py",
    "force-loop": SOLUTIONS / "force_loop.py",
    "adaptive-position": SOLUTIONS / "adaptive_position.py",
    "momentum-observer": SOLUTIONS / "momentum_observer.py",
}

#: Broken submissions: file name → (source, the status they must get, a phrase of the
#: message that says why).
BROKEN = {
    "hang.py": ("""
        from afe_lab.exercises import Controller

        class Hang(Controller):
            def step(self, t, q, qd):
                while True:
                    pass
        """, "timeout", "time limit"),
    "import_crash.py": ("""
        from afe_lab.exercises import Controller

        raise RuntimeError("boom at import")
        """, "error", "import_crash.py:3: RuntimeError: boom at import"),
    "step_exception.py": ("""
        import numpy as np
        from afe_lab.exercises import Controller

        class Exc(Controller):
            def step(self, t, q, qd):
                if t > 0.05:
                    return 1 / 0
                return np.zeros(2)
        """, "error", "step_exception.py:7: ZeroDivisionError"),
    "nan_torque.py": ("""
        import numpy as np
        from afe_lab.exercises import Controller

        class NaNTorque(Controller):
            def step(self, t, q, qd):
                return np.array([np.nan, 0.0])
        """, "error", "non-finite torque"),
    "wrong_shape.py": ("""
        import numpy as np
        from afe_lab.exercises import Controller

        class WrongShape(Controller):
            def step(self, t, q, qd):
                return np.zeros(3)
        """, "error", "has shape (3,), expected (2,)"),
    "reads_the_plant.py": ("""
        import numpy as np
        from afe_lab.exercises import Controller

        class ReadsThePlant(Controller):
            def setup(self):
                self.k_e = self.ctx.environment.stiffness

            def step(self, t, q, qd):
                return np.zeros(2)
        """, "error", "never the true parameters"),
    "sys_exit.py": ("""
        import sys
        import numpy as np
        from afe_lab.exercises import Controller

        class Quits(Controller):
            def step(self, t, q, qd):
                sys.exit(3)
        """, "error", "sys.exit(3)"),
}


def write_broken(folder: Path, names: list[str] | None = None) -> dict[str, Path]:
    """The broken submissions as files in ``folder``: name → path."""
    out = {}
    for name, (source, _, _) in BROKEN.items():
        if names is None or name in names:
            path = folder / name
            path.write_text(textwrap.dedent(source).lstrip())
            out[name] = path
    return out
