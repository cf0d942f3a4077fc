"""The lesson format: a good lesson file loads; malformed ones are refused with a
ConfigError naming the file and the key."""

from __future__ import annotations

from pathlib import Path

import pytest

from afe_lab.course.catalog import load_lesson
from afe_lab.errors import ConfigError
from lesson_runs import GOOD_TOML, write_lesson


def test_a_good_lesson_file_loads(tmp_path: Path) -> None:
    les = load_lesson(write_lesson(tmp_path / "99-good", GOOD_TOML))
    assert les.name == "good" and les.presets[0].expect == "fail"
    assert les.controls[0].value == 4e-3


@pytest.mark.parametrize(("edit", "key"), [
    (lambda s: s.replace('summary = "s"', 'sumary = "s"'), "lesson.sumary"),
    (lambda s: s.replace('summary = "s"', 'summary = 3'), "lesson.summary"),
    (lambda s: s.replace('summary = "s"', 'summary = "s"\nsettings = "some"'),
     "lesson.settings"),
    (lambda s: s.replace('summary = "s"', 'summary = "s"\nfigures = ["nope"]'),
     "lesson.figures"),
    (lambda s: s.replace('key = "gains.K_F"', 'key = "gains.K_X"'), "lesson.controls[0].key"),
    (lambda s: s.replace("min = 1e-4\nmax = 1e-2\n", ""), "lesson.controls[0]"),
    (lambda s: s.replace("max = 1e-2", "max = 1e-3"), "lesson.controls[0]"),
    (lambda s: s.replace('checks = ["completes"]', 'checks = ["complete"]'),
     "lesson.tasks[0].checks"),
    (lambda s: s.replace('"controller.force_update" = "printed"',
                         '"controller.force_update" = "backwards"'),
     "lesson.tasks[1].set.controller.force_update"),
    (lambda s: s.replace('expect = "fail"', 'expect = "maybe"'), "lesson.tasks[1].expect"),
    (lambda s: s.replace('title = "run"', 'title = "run"\nstatus = "diverged"'),
     "lesson.tasks[0].status"),
    (lambda s: s + '[[lesson.plots]]\ntitle = "p"\ncolumns = ["f_x +"]\n',
     "lesson.plots[0].columns"),
    (lambda s: s.replace("[lesson]", "[metrics]\nextra = [\"nope\"]\n[lesson]"),
     "metrics.extra"),
    (lambda s: s.replace("[lesson]", "[gains]\nK_X = 1.0\n[lesson]"), "gains.K_X"),
    (lambda s: s.replace('reduce = "final"', 'reduce = "median"'), "checks[0].reduce"),
    (lambda s: s.replace('min = 0.0999', ''), "checks[0]"),
    (lambda s: s.replace('expr = "t"', 'expr = "import(t)"'), "checks[0].expr"),
    (lambda s: s.replace("[sim]", "[sim\n"), "toml"),
])
def test_malformed_lesson_is_refused(tmp_path: Path, edit, key: str) -> None:
    path = write_lesson(tmp_path / "99-bad", edit(GOOD_TOML))
    with pytest.raises(ConfigError) as err:
        load_lesson(path)
    assert err.value.key == key, str(err.value)
    assert err.value.file and Path(err.value.file).resolve() == path.resolve()


def test_lesson_without_its_text_or_with_bad_latex(tmp_path: Path) -> None:
    path = write_lesson(tmp_path / "99-a", GOOD_TOML, md=None)
    with pytest.raises(ConfigError, match=r"lesson\.text"):
        load_lesson(path)
    path = write_lesson(tmp_path / "99-b", GOOD_TOML, md="An $\\undefinedcommand$.")
    with pytest.raises(ConfigError) as err:
        load_lesson(path)
    assert err.value.key == "text" and err.value.file.endswith("lesson.md")
    assert "undefinedcommand" in err.value.problem
