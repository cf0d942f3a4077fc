"""Lesson files the server tests write (a lesson outside lessons/, as an instructor ships
one)."""

from __future__ import annotations

from pathlib import Path


def all_lesson(folder: Path) -> Path:
    """A lesson on Simulation 1 with ``settings = "all"`` (every generic control stays
    editable) that lists one control, K_F on a log slider; returns its lesson.toml."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "lesson.md").write_text("# Every setting open\n")
    (folder / "lesson.toml").write_text(
        'extends = "paper-sim1"\ntitle = "Simulation 1, every setting open"\n\n'
        '[lesson]\nsummary = "Simulation 1 with settings = all"\nsettings = "all"\n\n'
        '[[lesson.controls]]\nkey = "gains.K_F"\nlabel = "K_F (force loop gain)"\n'
        'min = 1e-3\nmax = 2e-2\nscale = "log"\n')
    return folder / "lesson.toml"
