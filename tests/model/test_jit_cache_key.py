"""The numba cache key covers every module with compiled code."""

from __future__ import annotations

from pathlib import Path

from afe_lab.model.jit import KERNEL_MODULES

ROOT = Path(__file__).resolve().parents[2]


def test_every_compiled_module_is_in_the_cache_key():
    """A module with compiled code outside the cache key would leave stale machine code
    after an edit (numba does not see changes in the functions a function calls)."""
    app = ROOT / "app" / "afe_lab"
    compiled = {p.relative_to(app).with_suffix("").as_posix() for p in app.rglob("*.py")
                if "@njit" in p.read_text()}
    assert compiled, "no compiled module found: the test looks in the wrong place"
    assert {"loop/controller", "model/rnea", "loop/closed_loop"} <= compiled
    assert compiled <= set(KERNEL_MODULES)
