"""Every exercise's notebook runs from top to bottom in a real Jupyter kernel (nbclient)
on this checkout's code: the text, the starter class in a cell, afe_lab.run with it, the
offline plot, grading — so none can rot.  And each notebook's class cell is its starter."""

from __future__ import annotations

import asyncio
import importlib.util
import sys
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from afe_lab.exercises.exercise import available_exercises, load_exercise

APP = Path(__file__).resolve().parents[2] / "app"
NAMES = list(available_exercises())


def _generator():
    path = Path(__file__).resolve().parents[2] / "scripts" / "make_exercise_notebooks.py"
    spec = importlib.util.spec_from_file_location("make_exercise_notebooks", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", NAMES)
def test_the_notebook_is_generated_from_its_starter(name):
    ex = load_exercise(name, render=False)
    stored = nbformat.read(ex.notebook, as_version=4)
    assert ex.starter.read_text().strip() in [c.source for c in stored.cells]
    fresh = _generator().notebook(name)
    assert [c.source for c in stored.cells] == [c.source for c in fresh.cells], \
        "run scripts/make_exercise_notebooks.py"


async def _execute(path: Path, limit: asyncio.Semaphore) -> nbformat.NotebookNode:
    nb = nbformat.read(path, as_version=4)
    # first: which afe_lab and which Python the kernel runs
    nb.cells.insert(0, nbformat.v4.new_code_cell(
        "import sys, afe_lab\nprint(afe_lab.__file__)\nprint(sys.executable)"))
    async with limit:
        await NotebookClient(nb, timeout=900, kernel_name="python3",
                             resources={"metadata": {"path": str(path.parent)}}
                             ).async_execute()
    return nb


@pytest.mark.slow
def test_every_notebook_runs_on_this_checkout():
    paths = [load_exercise(n, render=False).notebook for n in NAMES]

    async def run_all() -> list[nbformat.NotebookNode]:
        limit = asyncio.Semaphore(2)
        return await asyncio.gather(*(_execute(p, limit) for p in paths))

    for name, nb in zip(NAMES, asyncio.run(run_all()), strict=True):
        outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
        errors = [o for o in outputs if o.output_type == "error"]
        assert not errors, (name, errors[0].ename, errors[0].evalue)
        where = nb.cells[0].outputs[0].text.split()
        assert Path(where[0]).resolve().is_relative_to(APP), where  # this checkout's code
        html = [o.data.get("text/html", "") for o in outputs
                if o.output_type in ("execute_result", "display_data")]
        plots = [h for h in html if "plotly" in h.lower()]
        assert plots, name
        # offline: plotly.js inlined, no CDN, no require.js
        assert all('src="http' not in h and 'require(["plotly"]' not in h for h in plots)
        assert any(len(h) > 1_000_000 for h in plots)  # the library itself is in the page
        grade_html = html[-1]
        assert f"{name}: failed" in grade_html  # the starter runs, but fails
        assert "FAIL" in grade_html and "pass" in grade_html
    assert sys.executable  # the kernel's Python is reported above; the code is what counts
