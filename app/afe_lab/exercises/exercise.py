"""The exercise format: folders ``lessons/exercises/<nn>-<name>/`` (package data) with

* ``exercise.toml`` — what it runs (a lesson plus overrides), what the student writes
  (a controller or an observer, the pieces of the law withheld), its checks, its plots
  and the held-out cases graded beside it;
* ``exercise.md`` — the text (Markdown + LaTeX → MathML, as the lessons');
* ``starter.py`` — a class that runs but fails the checks, with TODOs;
* ``notebook.ipynb`` — the same in Jupyter.

::

    [exercise]
    title    = "The adaptive force estimator (10): derive its sign"
    summary  = "one line for `afe-lab exercises`"
    kind     = "controller"            # or "observer"
    withheld = ["afe_rate"]            # pieces of ctx.law the student writes
    paper    = "Section 3, eqs. (10), (16)"

    [scenario]
    lesson = "paper-sim1"              # any scenario name or a TOML path beside this file
    set    = { "sim.duration" = 20.0 } # dotted overrides (sim.control is always "sampled")

    [[plots]]                          # as [[lesson.plots]]
    [[checks]]                         # as a lesson's [[checks]]

    [[cases]]                          # a held-out case: graded, not shown in the starter
    name   = "stiff-wall"
    title  = "a stiffer wall"
    set    = { "environment.stiffness" = 4000.0 }
    checks = ["force estimate", { name = "…", expr = "…", max = 0.4 }]  # optional

A case's ``checks`` picks checks of the exercise by name and may add new ones (tables);
without it the case is judged by all the exercise's checks.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config.expressions import parse_expression
from ..config.scenario import Scenario, load_scenario
from ..config.table_checks import refuse_unknown, string_list, string_value
from ..config.validation import validate
from ..course.markdown import render_markdown
from ..errors import ConfigError
from ..resources import data_dir
from .law import PIECES

EXERCISE_KEYS = {"title", "summary", "kind", "text", "starter", "notebook", "withheld",
                 "paper", "tags", "class"}
TOP_KEYS = {"exercise", "scenario", "plots", "checks", "cases"}
SCENARIO_KEYS = {"lesson", "set"}
CASE_KEYS = {"name", "title", "set", "checks"}
PLOT_KEYS = {"title", "columns", "unit"}
KINDS = ("controller", "observer")
_SLUG = re.compile(r"^[a-z0-9][a-z0-9-]*$")


@dataclass
class ExercisePlot:
    title: str
    columns: list[str]
    unit: str = ""


@dataclass
class Case:
    """A scenario the exercise is graded on: the exercise's own ("main") or a held-out
    one, with the overrides it adds and the checks it is judged by."""

    name: str
    title: str
    overrides: dict[str, Any] = field(default_factory=dict)
    checks: list[dict[str, Any]] = field(default_factory=list)


@dataclass
class Exercise:
    name: str
    number: str
    title: str
    summary: str
    kind: str
    folder: Path
    text: str
    html: str
    starter: Path
    notebook: Path | None
    lesson: str
    overrides: dict[str, Any]
    checks: list[dict[str, Any]]
    cases: list[Case]
    plots: list[ExercisePlot]
    withheld: tuple[str, ...] = ()
    class_name: str = ""
    paper: str = ""
    tags: list[str] = field(default_factory=list)

    @property
    def main(self) -> Case:
        """The exercise's own case (what the starter shows)."""
        return Case("main", self.title, {}, list(self.checks))

    @property
    def all_cases(self) -> list[Case]:
        """The main case, then the held-out ones."""
        return [self.main, *self.cases]

    def scenario(self, case: Case | str | None = None) -> Scenario:
        """The scenario of a case (the main one by default), sampled control, with the
        case's checks."""
        if isinstance(case, str):
            case = self.case(case)
        case = case or self.main
        base = self.lesson
        if base.endswith(".toml") and not Path(base).is_absolute():
            base = str(self.folder / base)
        scenario = load_scenario(base, {**self.overrides, **case.overrides,
                                        "sim.control": "sampled"})
        title = self.title if case.name == "main" else f"{self.title} — {case.title}"
        return scenario.with_overrides({"checks": case.checks, "lesson": {},
                                        "title": title})

    def case(self, name: str) -> Case:
        for c in self.all_cases:
            if c.name == name:
                return c
        raise ConfigError("case", f"exercise {self.name!r} has no case {name!r}; cases: "
                          f"{[c.name for c in self.all_cases]}")

    def with_cases(self, cases: list[Case]) -> Exercise:
        """A copy graded on more held-out cases (an instructor's private file)."""
        names = {c.name for c in self.all_cases}
        for c in cases:
            if c.name in names:
                raise ConfigError("cases", f"case {c.name!r} is already a case of "
                                  f"exercise {self.name!r}")
        copy = Exercise(**{**self.__dict__})
        copy.cases = [*self.cases, *cases]
        for case in cases:  # each must load, before anything runs
            try:
                copy.scenario(case)
            except ConfigError as exc:
                raise ConfigError(f"cases.{case.name}", str(exc)) from None
        return copy

    def to_dict(self) -> dict[str, Any]:
        """The listing of ``afe-lab exercises --json``."""
        return {"name": self.name, "title": self.title, "kind": self.kind,
                "scenario": self.lesson, "summary": self.summary,
                "checks": [c["name"] for c in self.checks],
                "cases": [c.name for c in self.cases]}

    def _repr_html_(self) -> str:
        """The text, in a notebook."""
        return f"<h2>{self.title}</h2>\n{self.html}"


# ---------------------------------------------------------------------- reading


def exercises_dir() -> Path:
    """``lessons/exercises/``: the shipped exercises."""
    return data_dir("lessons") / "exercises"


def available_exercises() -> dict[str, Path]:
    """name → folder of each shipped exercise, in folder order."""
    out = {}
    folder = exercises_dir()
    for path in sorted(folder.glob("*/exercise.toml")) if folder.is_dir() else []:
        head, _, tail = path.parent.name.partition("-")
        out[tail if head.isdigit() and tail else path.parent.name] = path.parent
    return out


def _checks(value: Any, key: str, file: str) -> list[dict[str, Any]]:
    checks = validate({"checks": value}, file)["checks"]
    names = [c["name"] for c in checks]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(key, f"repeated check name {dup[0]!r}", file)
    return checks


def parse_cases(value: Any, checks: list[dict[str, Any]], file: str) -> list[Case]:
    """The ``[[cases]]`` of an exercise (or of an instructor's file), validated."""
    if not isinstance(value, list) or not all(isinstance(c, dict) for c in value):
        raise ConfigError("cases", "must be an array of tables [[cases]]", file)
    by_name = {c["name"]: c for c in checks}
    out, seen = [], {"main"}
    for i, spec in enumerate(value):
        key = f"cases[{i}]"
        refuse_unknown(spec, CASE_KEYS, key, file)
        name = string_value(spec.get("name"), f"{key}.name", file)
        if not _SLUG.match(name) or name in seen:
            raise ConfigError(f"{key}.name", f"must be a new slug (a-z, 0-9, -), got "
                              f"{name!r}", file)
        seen.add(name)
        overrides = spec.get("set", {})
        if not isinstance(overrides, dict):
            raise ConfigError(f"{key}.set", "must be a table of dotted keys", file)
        chosen: list[dict[str, Any]] = []
        for j, item in enumerate(spec.get("checks", list(by_name))):
            if isinstance(item, str):
                if item not in by_name:
                    raise ConfigError(f"{key}.checks[{j}]", f"no check named {item!r}; "
                                      f"checks: {list(by_name)}", file)
                chosen.append(by_name[item])
            else:
                chosen.extend(_checks([item], f"{key}.checks[{j}]", file))
        out.append(Case(name, string_value(spec.get("title", name), f"{key}.title", file),
                        dict(overrides), chosen))
    return out


def _plots(value: Any, file: str) -> list[ExercisePlot]:
    if not isinstance(value, list) or not all(isinstance(p, dict) for p in value):
        raise ConfigError("plots", "must be an array of tables [[plots]]", file)
    out = []
    for i, spec in enumerate(value):
        key = f"plots[{i}]"
        refuse_unknown(spec, PLOT_KEYS, key, file)
        columns = string_list(spec.get("columns"), f"{key}.columns", file)
        for col in columns:
            try:
                parse_expression(col)
            except ValueError as exc:
                raise ConfigError(f"{key}.columns", str(exc), file) from None
        out.append(ExercisePlot(string_value(spec.get("title"), f"{key}.title", file), columns,
                                string_value(spec.get("unit", ""), f"{key}.unit", file, True)))
    return out


def load_exercise(name_or_folder: str | Path, render: bool = True) -> Exercise:
    """An exercise by name (``afe-update``) or folder, validated: its scenario and every
    case load, the starter exists.  A ConfigError names the file and the key."""
    folder = Path(name_or_folder)
    if not (folder / "exercise.toml").is_file():
        named = available_exercises()
        if str(name_or_folder) not in named:
            raise ConfigError("exercise", f"unknown exercise {str(name_or_folder)!r}; "
                              f"exercises: {list(named)}")
        folder = named[str(name_or_folder)]
    path = folder / "exercise.toml"
    file = str(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("toml", f"malformed TOML: {exc}", file) from None
    refuse_unknown(raw, TOP_KEYS, "", file)
    table = raw.get("exercise")
    if not isinstance(table, dict):
        raise ConfigError("exercise", "an exercise needs an [exercise] table", file)
    refuse_unknown(table, EXERCISE_KEYS, "exercise", file)
    kind = table.get("kind", "controller")
    if kind not in KINDS:
        raise ConfigError("exercise.kind", f"must be one of {list(KINDS)}, got {kind!r}", file)
    withheld = string_list(table.get("withheld", []), "exercise.withheld", file)
    for piece in withheld:
        if piece not in PIECES:
            raise ConfigError("exercise.withheld", f"unknown piece {piece!r}; pieces: "
                              f"{list(PIECES)}", file)
    sc = raw.get("scenario")
    if not isinstance(sc, dict):
        raise ConfigError("scenario", "needs a [scenario] table with 'lesson'", file)
    refuse_unknown(sc, SCENARIO_KEYS, "scenario", file)
    lesson = string_value(sc.get("lesson"), "scenario.lesson", file)
    overrides = sc.get("set", {})
    if not isinstance(overrides, dict):
        raise ConfigError("scenario.set", "must be a table of dotted keys", file)
    checks = _checks(raw.get("checks", []), "checks", file)
    if not checks:
        raise ConfigError("checks", "an exercise needs at least one [[checks]]", file)
    head, _, tail = folder.name.partition("-")
    name = tail if head.isdigit() and tail else folder.name
    files = {}
    for key, default in (("text", "exercise.md"), ("starter", "starter.py"),
                         ("notebook", "notebook.ipynb")):
        fname = string_value(table.get(key, default), f"exercise.{key}", file)
        files[key] = folder / fname
        if key != "notebook" and not files[key].is_file():
            raise ConfigError(f"exercise.{key}", f"file {fname!r} not found beside "
                              "exercise.toml", file)
    text = files["text"].read_text(encoding="utf-8")
    html = ""
    if render:
        try:
            html = render_markdown(text)
        except ValueError as exc:
            raise ConfigError("text", str(exc), str(files["text"])) from None
    exercise = Exercise(
        name=name, number=head if head.isdigit() else "",
        title=string_value(table.get("title"), "exercise.title", file),
        summary=string_value(table.get("summary"), "exercise.summary", file), kind=kind,
        folder=folder, text=text, html=html, starter=files["starter"],
        notebook=files["notebook"] if files["notebook"].is_file() else None,
        lesson=lesson, overrides=dict(overrides), checks=checks,
        cases=parse_cases(raw.get("cases", []), checks, file),
        plots=_plots(raw.get("plots", []), file), withheld=tuple(withheld),
        class_name=string_value(table.get("class", ""), "exercise.class", file, True),
        paper=string_value(table.get("paper", ""), "exercise.paper", file, True),
        tags=string_list(table.get("tags", []), "exercise.tags", file))
    for case in exercise.all_cases:  # every case's scenario must load
        try:
            exercise.scenario(case)
        except ConfigError as exc:
            raise ConfigError(f"cases.{case.name}" if case.name != "main" else "scenario",
                              str(exc), file) from None
    return exercise


def load_cases_file(path: str | Path, exercise: Exercise) -> list[Case]:
    """Held-out ``[[cases]]`` from an instructor's TOML file (checks by the exercise's
    names, or new ones)."""
    file = str(path)
    try:
        raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError("cases", "file not found", file) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("toml", f"malformed TOML: {exc}", file) from None
    refuse_unknown(raw, {"cases"}, "", file)
    cases = parse_cases(raw.get("cases", []), exercise.checks, file)
    if not cases:
        raise ConfigError("cases", "the file has no [[cases]]", file)
    return cases


def list_exercises() -> list[Exercise]:
    """Every shipped exercise, loaded (not rendered), in folder order."""
    return [load_exercise(folder, render=False) for folder in available_exercises().values()]
