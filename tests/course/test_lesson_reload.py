"""A loaded lesson is kept (the lab loads its lesson for every student who opens it),
and read again as soon as any file it comes from changes: its TOML, the file it extends,
its text; each caller gets a lesson of its own."""

from __future__ import annotations

from pathlib import Path

import pytest

from afe_lab.course import catalog
from afe_lab.course.catalog import load_lesson
from afe_lab.errors import ConfigError
from lesson_runs import GOOD_TOML, write_lesson


@pytest.fixture
def reads(monkeypatch) -> list[Path]:
    """The lesson files read from disk (not taken from what was kept)."""
    seen: list[Path] = []
    original = catalog._read_lesson

    def counted(path: Path, render: bool, sources: list[Path]):
        seen.append(path)
        return original(path, render, sources)

    monkeypatch.setattr(catalog, "_read_lesson", counted)
    return seen


def test_an_unchanged_lesson_is_read_once(tmp_path: Path, reads) -> None:
    path = write_lesson(tmp_path / "99-kept", GOOD_TOML, md="# Kept\n\n$F_d$ text\n")
    a, b = load_lesson(path), load_lesson(path)
    assert len(reads) == 1 and a == b and a is not b
    a.tasks.clear()
    a.scenario.data["gains"]["K_F"] = -1.0
    c = load_lesson(path)  # what the first caller did to its copy is its own
    assert len(c.tasks) == 2 and c.scenario.get("gains.K_F") != -1.0
    load_lesson(path, render=False)
    assert len(reads) == 2  # the listing's unrendered lesson is another


def test_an_edit_of_any_of_its_files_is_read_at_once(tmp_path: Path, reads) -> None:
    base = tmp_path / "base.toml"
    base.write_text('[gains]\nK_F = 0.002\n', encoding="utf-8")
    toml = f'extends = "../{base.name}"\n' + GOOD_TOML
    folder = tmp_path / "99-edited"
    path = write_lesson(folder, toml, md="# Before\n")
    assert "Before" in load_lesson(path).html
    (folder / "lesson.md").write_text("# Afters\n", encoding="utf-8")  # same length
    assert "Afters" in load_lesson(path).html and len(reads) == 2
    assert load_lesson(path).scenario.get("gains.K_F") == pytest.approx(0.002)
    base.write_text('[gains]\nK_F = 0.003\n', encoding="utf-8")  # same length
    assert load_lesson(path).scenario.get("gains.K_F") == pytest.approx(0.003)
    path.write_text(toml.replace('title = "t"', 'title = "u"'), encoding="utf-8")
    assert load_lesson(path).title == "u" and len(reads) == 4
    (folder / "lesson.md").unlink()
    with pytest.raises(ConfigError, match=r"lesson\.text"):
        load_lesson(path)
