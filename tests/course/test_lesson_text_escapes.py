"""The TOML escape class of bug: in a TOML *basic* string ("…") a backslash starts an
escape, so a LaTeX command written with one backslash silently becomes a control
character — ``"$\\tau$"`` with a single backslash is a TAB followed by "au", and the
panel shows "au".  ``\\b`` (\\beta), ``\\f`` (\\frac), ``\\n`` (\\nabla, \\neq, \\nu),
``\\r`` (\\rho) do the same.

Every shipped lesson's text, task text and answer (and every other string a student
reads) must be free of control characters, and every ``$…$`` must convert to MathML;
the lesson.toml sources must hold no basic-string escape that swallows a LaTeX command.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from afe_lab.course.catalog import load_lesson
from afe_lab.course.lesson import Lesson
from afe_lab.course.markdown import split_math
from lesson_runs import GOOD_TOML, NAMES, write_lesson

#: Control characters a rendered text may not hold (a newline is allowed).
_CONTROL = re.compile(r"[\x00-\x09\x0b-\x1f\x7f]")
#: A basic-string escape \b \t \n \f \r directly followed by letters: a LaTeX command
#: that lost its backslash (the escape itself is what a one-backslash LaTeX writes).
_SWALLOWED = re.compile(r"(?<!\\)(?:\\\\)*\\([btnfr])([A-Za-z]+)")


def student_strings(les: Lesson) -> list[tuple[str, str]]:
    """(where, text) of every string of a lesson that a student reads."""
    out = [("lesson.summary", les.summary), ("title", les.title), ("text", les.text)]
    out += [(f"lesson.objectives[{i}]", o) for i, o in enumerate(les.objectives)]
    for i, t in enumerate(les.tasks):
        out += [(f"lesson.tasks[{i}].title", t.title), (f"lesson.tasks[{i}].text", t.text),
                (f"lesson.tasks[{i}].answer", t.answer)]
        if t.predict is not None:
            out += [(f"lesson.tasks[{i}].predict.options[{k}].label", o.label)
                    for k, o in enumerate(t.predict.options)]
            out.append((f"lesson.tasks[{i}].predict.unit", t.predict.unit))
    out += [(f"lesson.controls[{i}].label", c.label) for i, c in enumerate(les.controls)]
    out += [(f"lesson.controls[{i}].help", c.help) for i, c in enumerate(les.controls)]
    out += [(f"lesson.plots[{i}].title", p.title) for i, p in enumerate(les.plots)]
    out += [(f"checks[{i}].description", str(c.get("description", "")))
            for i, c in enumerate(les.checks)]
    return out


def control_characters(les: Lesson) -> list[str]:
    """'<where>: <char> before <context>' for each control character a student would see."""
    bad = []
    for where, text in student_strings(les):
        for m in _CONTROL.finditer(text):
            context = text[m.end(): m.end() + 12]
            bad.append(f"{where}: {m.group()!r} before {context!r}")
    return bad


def stray_dollars(les: Lesson) -> list[str]:
    """Strings with a '$' left outside math after splitting (an unclosed or broken
    ``$…$``, e.g. one a swallowed \\n split over two lines)."""
    bad = []
    for where, text in student_strings(les):
        rest, _ = split_math(text)
        rest = re.sub(r"`[^`]*`", "", rest)  # code spans are left alone
        rest = re.sub(r"(?ms)^\s*```.*?^\s*```", "", rest)
        if re.search(r"\$(?!\d)", rest):
            bad.append(f"{where}: {text[:80]!r}")
    return bad


def swallowed_escapes(toml_path: Path) -> list[str]:
    """'<line>: \\<x><letters>' for each basic-string escape that ate a LaTeX command."""
    bad = []
    for lineno, line in enumerate(toml_path.read_text(encoding="utf-8").splitlines(), 1):
        code = "" if line.lstrip().startswith("#") else line
        for segment in re.findall(r'"((?:[^"\\]|\\.)*)"', code):  # basic strings only
            for m in _SWALLOWED.finditer(segment):
                bad.append(f"line {lineno}: \\{m.group(1)}{m.group(2)}")
    return bad


@pytest.mark.parametrize("name", NAMES)
def test_rendered_texts_hold_no_control_characters(name: str) -> None:
    assert control_characters(load_lesson(name)) == []


@pytest.mark.parametrize("name", NAMES)
def test_every_dollar_is_math_and_converts(name: str) -> None:
    les = load_lesson(name)  # renders everything: a bad $…$ raises ConfigError
    assert stray_dollars(les) == []
    for task in les.tasks:
        assert task.html.count("<math") == len(split_math(task.text)[1])
        assert task.answer_html.count("<math") == len(split_math(task.answer)[1])
    for text, html in zip(les.objectives, les.objectives_html, strict=True):
        assert html.count("<math") == len(split_math(text)[1])


@pytest.mark.parametrize("name", NAMES)
def test_lesson_toml_escapes_swallow_no_latex(name: str) -> None:
    assert swallowed_escapes(load_lesson(name, render=False).folder / "lesson.toml") == []


def test_the_checks_catch_a_single_backslash(tmp_path: Path) -> None:
    """The three checks find the bug class in a lesson written with it."""
    toml = GOOD_TOML.replace('title = "run"', 'title = "run"\ntext = "the torque $\\tau$ and '
                             '$\\nabla V$"')
    path = write_lesson(tmp_path / "99-escapes", toml)
    les = load_lesson(path)
    assert les.tasks[0].text.startswith("the torque $\tau$")  # TOML made a TAB of it
    assert control_characters(les)[0].startswith("lesson.tasks[0].text: '\\t' before 'au$")
    assert any("lesson.tasks[0].text" in b for b in stray_dollars(les))  # \n split the $…$
    assert swallowed_escapes(path) == ["line 13: \\tau", "line 13: \\nabla"]
    fixed = write_lesson(tmp_path / "99-fixed", toml.replace("\\tau", "\\\\tau").replace(
        "\\nabla", "\\\\nabla"))
    les = load_lesson(fixed)
    assert control_characters(les) == [] and stray_dollars(les) == []
    assert swallowed_escapes(fixed) == []
