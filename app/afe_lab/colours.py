"""One colour per quantity, everywhere: the lab's plots, arrows, trails and header, and the
reports' figures (Fig. 6 and the lesson panels).

Three roles, so that a student reads the same colour as the same thing on every view:

* :data:`REAL` (blue) — what the plant does: the real contact force F, the tool's path;
* :data:`ESTIMATE` (red) — what the controller believes: F̂ of the AFE (10), Ξ̂ of (11);
* :data:`REFERENCE` (black, dashed in the plots) — what is asked or true: F_d, p_d, 1/K_e.

No imports: the bottom layer, for the server and the reports alike.
"""

from __future__ import annotations

#: real F, the tool's position and path (blue)
REAL = "#1f77b4"
#: F̂ (the AFE's estimate) and Ξ̂ (the compliance estimate) (red)
ESTIMATE = "#d62728"
#: F_d, p_d and the true values an estimate is compared with (black)
REFERENCE = "#222222"


def rgb(colour: str) -> tuple[int, int, int]:
    """``"#1f77b4"`` → ``(31, 119, 180)``."""
    text = colour.lstrip("#")
    if len(text) != 6:
        raise ValueError(f"colour: expected #rrggbb, got {colour!r}")
    return int(text[0:2], 16), int(text[2:4], 16), int(text[4:6], 16)


def rgba(colour: str, alpha: float) -> str:
    """``"#1f77b4"``, 0.55 → ``"rgba(31,119,180,0.55)"`` (a pale line under another)."""
    r, g, b = rgb(colour)
    return f"rgba({r},{g},{b},{alpha:g})"


def column_colour(column: str) -> str | None:
    """The colour of a trace column by what it is: ``f_x`` → :data:`REAL`, ``f_x_hat``
    and ``xi_x_hat`` → :data:`ESTIMATE`, ``f_x_des``, ``x_des`` and ``xi_x_true`` →
    :data:`REFERENCE`, a tool coordinate ``x`` → :data:`REAL`; None for any other column
    (or expression), which keeps the plot's own colour cycle."""
    name = column.strip()
    axes = ("x", "y", "z")
    for a in axes:
        if name in (f"f_{a}", a):
            return REAL
        if name in (f"f_{a}_hat", f"xi_{a}_hat"):
            return ESTIMATE
        if name in (f"f_{a}_des", f"{a}_des", f"xi_{a}_true"):
            return REFERENCE
    return None
