"""Validation of a lesson's ``[lesson]`` table (the format of :mod:`.lesson`, documented
for instructors in ``lessons/README.md``) against its scenario: every key, type and
reference (checks, metrics of :data:`~afe_lab.analysis.registry.EXTRA_METRICS`, figures
of :data:`~afe_lab.report.figures.REPORT_FIGURES`, schema keys of the controls, the
presets' overrides, the plots' expressions) checked, a bad one reported as a
:class:`~afe_lab.errors.ConfigError` naming the file and the key; the texts rendered to
HTML with MathML (:mod:`.markdown`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..analysis.registry import EXTRA_METRICS
from ..config.expressions import parse_expression
from ..config.scenario import Scenario, available_scenarios, get_dotted
from ..config.schema import SCHEMA, Field, schema_field
from ..config.table_checks import refuse_unknown, string_list, string_value, table_list
from ..errors import ConfigError
from ..report.figures import REPORT_FIGURES
from .lesson import (
    CONTROL_KEYS,
    CONTROL_KINDS,
    EXPECTS,
    INSTRUCTOR_NOTES,
    LESSON_KEYS,
    LEVELS,
    PLOT_KEYS,
    REVEALS,
    SCALES,
    SETTINGS,
    TASK_KEYS,
    Control,
    Plot,
    Task,
)
from .markdown import render_markdown
from .prediction import parse_prediction

_SLUG = re.compile(r"^[a-z0-9][a-z0-9-]*$")
#: What a prerequisite that means a lesson looks like (a concept is written in words).
_LESSON_LIKE = re.compile(r"^[a-z0-9]+(-[a-z0-9]+)+$")
#: The longest lesson a course plans for [min].
MAX_MINUTES = 600


def _number(value: Any, key: str, file: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
            float(value)):
        raise ConfigError(key, f"must be a finite number, got {value!r}", file)
    return float(value)


def _render(text: str, key: str, file: str) -> str:
    try:
        return render_markdown(text)
    except ValueError as exc:
        raise ConfigError(key, str(exc), file) from None


def _control(spec: dict[str, Any], key: str, file: str, scenario: Scenario) -> Control:
    refuse_unknown(spec, CONTROL_KEYS, key, file)
    target = string_value(spec.get("key"), f"{key}.key", file)
    try:
        fspec = schema_field(target)
    except ConfigError as exc:
        raise ConfigError(f"{key}.key", f"{target!r}: {exc.problem}", file) from None
    locked = spec.get("locked", False)
    if not isinstance(locked, bool):
        raise ConfigError(f"{key}.locked", f"must be true or false, got {locked!r}", file)
    kind = fspec.kind
    if kind == "table" and target.count(".") > _depth(target, fspec):
        kind = "float"  # one entry of a table by name, e.g. initial.phi_hat.m2
    try:
        value = get_dotted(scenario.data, target)
    except (KeyError, TypeError):
        raise ConfigError(f"{key}.key", f"{target!r} has no value in this lesson; set it "
                          "in the scenario first", file) from None
    if kind not in CONTROL_KINDS and not locked:
        raise ConfigError(f"{key}.key", f"{target!r} ({kind}) cannot be a slider, toggle "
                          f"or menu; controls take {list(CONTROL_KINDS)}, or set "
                          "locked = true to show it read-only", file)
    if kind in ("table", "signals", "signal_list", "checks", "any") and not isinstance(
            value, int | float | str | bool):
        raise ConfigError(f"{key}.key", f"{target!r} is a table: name one of its values",
                          file)
    control = Control(key=target, label=string_value(spec.get("label", target), f"{key}.label",
                                                file),
                      kind="number" if kind in ("float", "gain", "int") else kind,
                      value=value, unit=fspec.unit,
                      help=string_value(spec.get("help", fspec.doc), f"{key}.help", file, True),
                      choices=list(fspec.choices), locked=locked)
    if "scale" in spec:
        if spec["scale"] not in SCALES:
            raise ConfigError(f"{key}.scale", f"must be one of {list(SCALES)}, got "
                              f"{spec['scale']!r}", file)
        control.scale = spec["scale"]
    if control.kind != "number":
        for bound in ("min", "max", "step"):
            if bound in spec:
                raise ConfigError(f"{key}.{bound}", f"{target!r} is a {kind}: it has "
                                  "no range", file)
        return control
    for bound in ("min", "max", "step"):
        if bound in spec:
            setattr(control, bound, _number(spec[bound], f"{key}.{bound}", file))
    if not control.locked and (control.min is None or control.max is None):
        raise ConfigError(key, f"a slider for {target!r} needs 'min' and 'max' (or "
                          "locked = true)", file)
    if control.min is not None and control.max is not None:
        if control.min >= control.max:
            raise ConfigError(f"{key}.max", f"must be greater than min ({control.min:g})",
                              file)
        if control.scale == "log" and control.min <= 0:
            raise ConfigError(f"{key}.min", "a log-scale slider needs min > 0", file)
        for bound in (control.min, control.max):
            try:
                scenario.with_overrides({target: bound})
            except ConfigError as exc:
                raise ConfigError(key, f"range [{control.min:g}, {control.max:g}] is not "
                                  f"valid for {target!r}: {exc.problem}", file) from None
        values = value if isinstance(value, list) else [value]
        for v in values:
            if isinstance(v, int | float) and not control.min <= v <= control.max:
                raise ConfigError(key, f"the lesson's value {v!r} of {target!r} is outside "
                                  f"[{control.min:g}, {control.max:g}]", file)
    if control.step is not None and control.step <= 0:
        raise ConfigError(f"{key}.step", "must be > 0", file)
    return control


def _depth(target: str, fspec: Field) -> int:
    """Dots in the schema path of a table field (initial.phi_hat → 1)."""
    node: Any = SCHEMA
    for depth, part in enumerate(target.split(".")):
        node = node[part]
        if node is fspec:
            return depth
    return target.count(".")


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")[:60] or "task"


def _task(spec: dict[str, Any], key: str, file: str, scenario: Scenario,
          check_names: set[str], render: bool) -> Task:
    refuse_unknown(spec, TASK_KEYS, key, file)
    title = string_value(spec.get("title"), f"{key}.title", file)
    task = Task(title=title, name=string_value(spec.get("name", _slug(title)), f"{key}.name", file),
                text=string_value(spec.get("text", ""), f"{key}.text", file, True),
                answer=string_value(spec.get("answer", ""), f"{key}.answer", file, True))
    if not _SLUG.match(task.name):
        raise ConfigError(f"{key}.name", f"must be a slug (a-z, 0-9, -), got {task.name!r}",
                          file)
    for which in ("checks", "fails", "passes"):
        names = string_list(spec.get(which, []), f"{key}.{which}", file)
        for c in names:
            if c not in check_names:
                raise ConfigError(f"{key}.{which}", f"no check named {c!r}; checks: "
                                  f"{sorted(check_names)}", file)
        setattr(task, which, names)
    if "set" in spec:
        overrides = spec["set"]
        if not isinstance(overrides, dict) or not overrides:
            raise ConfigError(f"{key}.set", 'must be a table of dotted keys, e.g. set = '
                              '{ "gains.K_F" = 0.01 }', file)
        try:
            scenario.with_overrides(overrides)
        except ConfigError as exc:
            raise ConfigError(f"{key}.set.{exc.key}", exc.problem, file) from None
        task.preset = dict(overrides)
    expectation = [k for k in ("expect", "fails", "passes", "status") if k in spec]
    if expectation and not task.preset:
        raise ConfigError(f"{key}.{expectation[0]}", "an expected outcome needs a preset: "
                          "add set = { … }", file)
    if "expect" in spec:
        if spec["expect"] not in EXPECTS:
            raise ConfigError(f"{key}.expect", f"must be one of {list(EXPECTS)}, got "
                              f"{spec['expect']!r}", file)
        task.expect = spec["expect"]
    both = set(task.fails) & set(task.passes)
    if both:
        raise ConfigError(f"{key}.passes", f"{sorted(both)} also listed in fails", file)
    if task.expect == "pass" and task.fails:
        raise ConfigError(f"{key}.fails", 'contradicts expect = "pass"', file)
    if "status" in spec:
        if spec["status"] not in ("completed", "diverged"):
            raise ConfigError(f"{key}.status", "must be \"completed\" or \"diverged\", got "
                              f"{spec['status']!r}", file)
        task.status = spec["status"]
    if "predict" in spec:
        task.predict = parse_prediction(spec["predict"], f"{key}.predict", file, check_names)
    if "reveal" in spec:
        if spec["reveal"] not in REVEALS:
            raise ConfigError(f"{key}.reveal", f"must be one of {list(REVEALS)}, got "
                              f"{spec['reveal']!r}", file)
        task.reveal = spec["reveal"]
    if render:
        task.html = _render(task.text, f"{key}.text", file)
        task.answer_html = _render(task.answer, f"{key}.answer", file)
    return task


def _course_fields(table: Mapping[str, Any], file: str, folder: Path | None,
                   render: bool) -> dict[str, Any]:
    """The course layer of ``[lesson]``: objectives, prerequisites, minutes, level."""
    objectives = string_list(table.get("objectives", []), "lesson.objectives", file)
    prerequisites = string_list(table.get("prerequisites", []), "lesson.prerequisites", file)
    lessons = set(available_scenarios())
    own = folder.name.partition("-")[2] if folder is not None else ""
    for i, item in enumerate(prerequisites):
        if item == own:
            raise ConfigError(f"lesson.prerequisites[{i}]", "a lesson cannot be its own "
                              "prerequisite", file)
        if item not in lessons and _LESSON_LIKE.match(item):
            raise ConfigError(f"lesson.prerequisites[{i}]", f"no lesson named {item!r} "
                              f"(lessons: {sorted(lessons)}); write a concept in words",
                              file)
    minutes = table.get("minutes")
    if minutes is not None and (isinstance(minutes, bool) or not isinstance(minutes, int)
                                or not 1 <= minutes <= MAX_MINUTES):
        raise ConfigError("lesson.minutes", f"must be a whole number of minutes in "
                          f"[1, {MAX_MINUTES}], got {minutes!r}", file)
    level = table.get("level", "")
    if level != "" and level not in LEVELS:
        raise ConfigError("lesson.level", f"must be one of {list(LEVELS)}, got {level!r}", file)
    return {
        "objectives": objectives,
        "objectives_html": [_render(o, f"lesson.objectives[{i}]", file) if render else ""
                            for i, o in enumerate(objectives)],
        "prerequisites": prerequisites, "minutes": minutes, "level": level,
    }


def validate_lesson_table(table: Any, scenario: Scenario, file: str,
                          folder: Path | None = None, render: bool = True
                          ) -> dict[str, Any]:
    """Check a ``[lesson]`` table against its scenario; return its parts, parsed.

    ``file`` names lesson.toml in every error; the text file is read from ``folder``.
    """
    if not isinstance(table, dict) or not table:
        raise ConfigError("lesson", "a lesson needs a [lesson] table with at least "
                          "'summary' (see lessons/README.md)", file)
    refuse_unknown(table, LESSON_KEYS, "lesson", file)
    out: dict[str, Any] = {
        "summary": string_value(table.get("summary"), "lesson.summary", file),
        "paper": string_value(table.get("paper", ""), "lesson.paper", file, True),
        "tags": string_list(table.get("tags", []), "lesson.tags", file),
        "settings": table.get("settings", "listed"),
        "figures": string_list(table.get("figures", []), "lesson.figures", file),
    }
    if out["settings"] not in SETTINGS:
        raise ConfigError("lesson.settings", f"must be one of {list(SETTINGS)}, got "
                          f"{out['settings']!r}", file)
    for name in out["figures"]:
        if name not in REPORT_FIGURES:
            raise ConfigError("lesson.figures", f"unknown figure {name!r}; known: "
                              f"{sorted(REPORT_FIGURES)}", file)
    for name in scenario.get("metrics.extra"):
        if name not in EXTRA_METRICS:
            raise ConfigError("metrics.extra", f"unknown metric {name!r}; known: "
                              f"{sorted(EXTRA_METRICS)}", file)
    checks = scenario.checks
    check_names = [c["name"] for c in checks]
    dup = {c for c in check_names if check_names.count(c) > 1}
    if dup:
        raise ConfigError("checks", f"repeated check name {sorted(dup)[0]!r}", file)
    for i, c in enumerate(checks):
        if "metric" in c and not isinstance(c["metric"], str):
            raise ConfigError(f"checks[{i}].metric", "must be a string", file)
    names = set(check_names)

    out.update(_course_fields(table, file, folder, render))

    text_name = string_value(table.get("text", "lesson.md"), "lesson.text", file)
    if Path(text_name).name == INSTRUCTOR_NOTES:
        raise ConfigError("lesson.text", f"{INSTRUCTOR_NOTES} holds the instructor's notes; "
                          "the student's text must be another file", file)
    text_path = (folder or Path(file).parent) / text_name
    if not text_path.is_file():
        raise ConfigError("lesson.text", f"text file {text_name!r} not found beside the "
                          "lesson", file)
    out["text"] = text_path.read_text(encoding="utf-8")
    out["html"] = _render(out["text"], "text", str(text_path)) if render else ""

    controls, seen = [], set()
    for i, spec in enumerate(table_list(table.get("controls", []), "lesson.controls", file)):
        c = _control(spec, f"lesson.controls[{i}]", file, scenario)
        if c.key in seen:
            raise ConfigError(f"lesson.controls[{i}].key", f"{c.key!r} listed twice", file)
        seen.add(c.key)
        controls.append(c)
    out["controls"] = controls

    tasks, tnames = [], set()
    for i, spec in enumerate(table_list(table.get("tasks", []), "lesson.tasks", file)):
        task = _task(spec, f"lesson.tasks[{i}]", file, scenario, names, render)
        if task.name in tnames:
            raise ConfigError(f"lesson.tasks[{i}].name", f"{task.name!r} used twice (give "
                              "the task a name)", file)
        tnames.add(task.name)
        tasks.append(task)
    out["tasks"] = tasks

    plots = []
    for i, spec in enumerate(table_list(table.get("plots", []), "lesson.plots", file)):
        key = f"lesson.plots[{i}]"
        refuse_unknown(spec, PLOT_KEYS, key, file)
        columns = string_list(spec.get("columns"), f"{key}.columns", file)
        if not columns:
            raise ConfigError(f"{key}.columns", "must name at least one column", file)
        for col in columns:
            try:
                parse_expression(col)
            except ValueError as exc:
                raise ConfigError(f"{key}.columns", str(exc), file) from None
        plots.append(Plot(title=string_value(spec.get("title"), f"{key}.title", file),
                          columns=columns,
                          unit=string_value(spec.get("unit", ""), f"{key}.unit", file, True)))
    out["plots"] = plots

    return out
