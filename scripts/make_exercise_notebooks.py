"""Write lessons/exercises/<nn>-<name>/notebook.ipynb from each exercise's starter.py:
the text, the starter class in a cell, a run, its plot, and grading.  Run it after
editing a starter (tests/exercises/test_notebooks.py checks the two agree):

    PYTHONPATH=app python3 scripts/make_exercise_notebooks.py
"""

from __future__ import annotations

import nbformat

from afe_lab.exercises import load_class, load_exercise
from afe_lab.exercises.exercise import available_exercises

EXTRA = {
    "afe-update": [
        ("markdown", "## The sign, on the run\n\nThe starter records $S_p$ and "
                     "$\\dot{\\hat F}$ at every sample; the trace has the true $F$. Do the two "
                     "force terms of $\\dot V$ cancel?"),
        ("code", "from afe_lab.exercises.lyapunov import afe_terms, describe_terms\n\n"
                 "ctl = result.controller\n"
                 "print(describe_terms(afe_terms(result, ctl.record, ctl.ctx.gains.Gamma_F)))"),
    ],
}


def notebook(name: str) -> nbformat.NotebookNode:
    ex = load_exercise(name, render=False)
    cls = load_class(ex.starter)
    role = "observer" if ex.kind == "observer" else "controller"
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    cells = [
        nbformat.v4.new_markdown_cell(
            f"# Exercise {name}: {ex.title}\n\n{ex.summary}\n\nThe next cell shows the "
            "exercise's text. Then write your class in the cell after it (the starter: it "
            "runs, but fails the checks), run it on the true plant, plot it beside the "
            "paper's law, and grade it on the held-out cases."),
        nbformat.v4.new_code_cell(
            "import afe_lab\nfrom afe_lab.exercises import grade, load_exercise\n\n"
            f"ex = load_exercise({name!r})\nex"),
        nbformat.v4.new_markdown_cell("## Your class\n\nFill in the TODOs."),
        nbformat.v4.new_code_cell(ex.starter.read_text(encoding="utf-8").strip()),
        nbformat.v4.new_markdown_cell(
            f"## Run it\n\n`afe_lab.run(ex, {role}={cls.__name__})` runs the exercise's "
            f"scenario ({ex.lesson}) with your class: a trace with every column of the "
            "built-in run, its checks and its summary."),
        nbformat.v4.new_code_cell(f"result = afe_lab.run(ex, {role}={cls.__name__})\nresult"),
        nbformat.v4.new_code_cell("result.plot()  # yours solid, the paper's law dashed"),
    ]
    for kind, text in EXTRA.get(name, []):
        cells.append(nbformat.v4.new_markdown_cell(text) if kind == "markdown"
                     else nbformat.v4.new_code_cell(text))
    cells += [
        nbformat.v4.new_markdown_cell(
            "## Grade it\n\nThe exercise's checks on its own run and on held-out cases "
            "(other walls, gains, waveforms). The same as `afe-lab grade "
            f"{name} FILE.py`, here in the notebook."),
        nbformat.v4.new_code_cell(f"grade(ex, {cls.__name__})"),
    ]
    for i, cell in enumerate(cells):
        cell.id = f"{name}-{i}"  # stable ids: the file changes only with its content
    nb.cells = cells
    return nb


def main() -> None:
    for name, folder in available_exercises().items():
        path = folder / "notebook.ipynb"
        nbformat.write(notebook(name), path)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
