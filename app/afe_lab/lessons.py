"""Lessons: folders ``lessons/<nn>-<slug>/`` with ``lesson.toml`` (a scenario plus a
``[lesson]`` table and ``[[checks]]``) and ``lesson.md`` (the text for the student).

The format is documented for instructors in ``lessons/README.md``; in short::

    [lesson]
    summary  = "one line for the lesson picker"          # required
    text     = "lesson.md"                               # Markdown + LaTeX ($…$, $$…$$)
    paper    = "Section 5, Simulation 1, Fig. 6"         # where it is in the paper
    tags     = ["paper", "force control"]
    settings = "listed"        # the lab shows only [[lesson.controls]]; "all": every key
    figures  = ["afe_bode"]    # extra report figures (REPORT_FIGURES)

    [[lesson.controls]]        # a slider / toggle / menu in the lab, or a locked value
    key = "gains.K_F"; label = "K_F"; min = 1e-3; max = 2e-2; scale = "log"; locked = false

    [[lesson.tasks]]           # what the student does; met when all its checks pass
    title = "…"; text = "…"; checks = ["force tracking"]; answer = "…"

    [[lesson.tasks]]           # a task with a preset: overrides the lab applies on request,
    title = "…"; text = "…"    # and the outcome the lesson expects (the tests verify it)
    set = { "controller.force_update" = "printed" }
    fails = ["force tracking"]; passes = []; status = "diverged"   # or: expect = "fail"

    [[lesson.plots]]           # live plots in the lab, a panel in the report
    title = "…"; columns = ["f_x_des", "f_x_hat", "f_x"]; unit = "N"

:func:`load_lesson` validates all of it (a :class:`~afe_lab.errors.ConfigError` names
the file and the key) and renders the text to HTML with MathML (``latex2mathml``,
offline; Chromium renders MathML natively).  :func:`list_lessons` is what
``afe-lab lessons [--json]`` prints.  :func:`report_figures` gives the extra figures of
a lesson's ``report.html``; :func:`task_status` marks tasks met from check results.

Importing this module registers the lesson metrics in
:data:`afe_lab.analysis.EXTRA_METRICS` (with :mod:`afe_lab.bandwidth`'s):
``gain_condition``, ``estimate_runaway``, ``first_contact``, ``parameter_convergence``.
"""

from __future__ import annotations

import html
import math
import re
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from . import bandwidth
from .analysis import EXTRA_METRICS, gain_condition, parse_expression
from .errors import ConfigError
from .scenario import (
    Field,
    Scenario,
    available_scenarios,
    get_dotted,
    load_scenario,
    resolve_scenario_path,
    schema_field,
)
from .trace import Trace

# ------------------------------------------------------------------ the format

LESSON_KEYS = {"summary", "text", "paper", "tags", "settings", "figures", "controls",
               "tasks", "plots"}
CONTROL_KEYS = {"key", "label", "min", "max", "step", "scale", "locked", "help"}
TASK_KEYS = {"name", "title", "text", "checks", "answer", "set", "expect", "fails", "passes",
             "status"}
PLOT_KEYS = {"title", "columns", "unit"}
EXPECTS = ("pass", "fail")
SETTINGS = ("listed", "all")
SCALES = ("linear", "log")
CONTROL_KINDS = ("float", "gain", "int", "bool", "choice")
_SLUG = re.compile(r"^[a-z0-9][a-z0-9-]*$")


@dataclass
class Control:
    """One setting the lab shows: a slider (number), a toggle (bool) or a menu (choice).

    ``value`` is the lesson scenario's value; ``locked`` controls are shown, not editable.
    """

    key: str
    label: str
    kind: str
    value: Any
    unit: str = ""
    min: float | None = None
    max: float | None = None
    step: float | None = None
    scale: str = "linear"
    locked: bool = False
    help: str = ""
    choices: list[Any] = field(default_factory=list)


@dataclass
class Task:
    """Something for the student to do or answer.

    Three kinds: a *question* (no checks, no preset: it is never marked); a *check task*
    (``checks``: met when all of them pass); a *preset task* (``preset``: dotted-key
    overrides the lab applies on request, with the outcome the lesson expects of them —
    ``fails``/``passes`` name checks, ``expect`` "pass" means every check of ``checks``
    (or of the lesson) passes and "fail" at least one fails, ``status`` the run's end).
    A preset task is met when a run with its preset shows the expected outcome.
    """

    title: str
    name: str = ""
    text: str = ""
    html: str = ""
    checks: list[str] = field(default_factory=list)
    answer: str = ""
    answer_html: str = ""
    preset: dict[str, Any] = field(default_factory=dict)
    expect: str | None = None
    fails: list[str] = field(default_factory=list)
    passes: list[str] = field(default_factory=list)
    status: str | None = None

    @property
    def kind(self) -> str:
        return "preset" if self.preset else ("check" if self.checks else "question")


@dataclass
class Plot:
    title: str
    columns: list[str]
    unit: str = ""


@dataclass
class Lesson:
    name: str
    title: str
    summary: str
    robot: str
    folder: Path
    scenario: Scenario
    text: str
    html: str
    paper: str = ""
    tags: list[str] = field(default_factory=list)
    settings: str = "listed"
    figures: list[str] = field(default_factory=list)
    controls: list[Control] = field(default_factory=list)
    tasks: list[Task] = field(default_factory=list)
    plots: list[Plot] = field(default_factory=list)

    @property
    def checks(self) -> list[dict[str, Any]]:
        return self.scenario.checks

    @property
    def presets(self) -> list[Task]:
        """The tasks with a preset, in order."""
        return [t for t in self.tasks if t.preset]

    def task(self, name_or_index: str | int) -> Task:
        """A task by its name (or title) or its index."""
        if isinstance(name_or_index, int):
            return self.tasks[name_or_index]
        for t in self.tasks:
            if name_or_index in (t.name, t.title):
                return t
        raise ConfigError("task", f"lesson {self.name!r} has no task {name_or_index!r}; "
                          f"tasks: {[t.name for t in self.tasks]}")

    def preset_scenario(self, name_or_index: str | int) -> Scenario:
        """The lesson's scenario with a task's preset applied."""
        return self.scenario.with_overrides(self.task(name_or_index).preset)

    def to_dict(self) -> dict[str, Any]:
        """Everything but the scenario object, JSON-serialisable (for the lab)."""
        out = asdict(self)
        out.pop("scenario")
        out["folder"] = str(self.folder)
        out["checks"] = self.checks
        for task, d in zip(self.tasks, out["tasks"], strict=True):
            d["kind"] = task.kind
        return out


# -------------------------------------------------------------------- markdown

_FENCE = re.compile(r"^\s*(```|~~~)")


def _split_math(text: str) -> tuple[str, list[tuple[str, bool]]]:
    """Replace $…$ / $$…$$ outside code by placeholders; return (text, [(latex, display)]).

    Rules: ``\\$`` is a dollar sign; ``$$…$$`` may span lines; an inline ``$…$`` stays
    on one line, holds no backtick, does not start before a space nor end after one, and
    its closing ``$`` is not followed by a digit (so "costs $5 and $6" is text).
    """
    maths: list[tuple[str, bool]] = []
    out: list[str] = []
    i, n = 0, len(text)
    in_fence = False
    line_start = True
    while i < n:
        if line_start:
            end = text.find("\n", i)
            line = text[i : end if end >= 0 else n]
            if _FENCE.match(line):
                in_fence = not in_fence
                out.append(line + ("\n" if end >= 0 else ""))
                i = end + 1 if end >= 0 else n
                continue
            if in_fence:
                out.append(line + ("\n" if end >= 0 else ""))
                i = end + 1 if end >= 0 else n
                continue
        ch = text[i]
        line_start = ch == "\n"
        if ch == "\\" and i + 1 < n and text[i + 1] == "$":
            out.append("&#36;")
            i += 2
            continue
        if ch == "`":
            j = i
            while j < n and text[j] == "`":
                j += 1
            ticks = text[i:j]
            close = text.find(ticks, j)
            if close < 0:
                out.append(ticks)
                i = j
                continue
            out.append(text[i : close + len(ticks)])
            i = close + len(ticks)
            continue
        if ch == "$":
            if text.startswith("$$", i):
                close = text.find("$$", i + 2)
                if close < 0:
                    raise ValueError("a $$ display equation is not closed")
                maths.append((text[i + 2 : close].strip(), True))
                out.append(f"MATHXPLACEHOLDER{len(maths) - 1}X")
                i = close + 2
                continue
            if i + 1 < n and not text[i + 1].isspace():
                j = i + 1
                while j < n and text[j] not in "\n`":
                    if text[j] == "\\":
                        j += 2
                        continue
                    if text[j] == "$":
                        break
                    j += 1
                if j < n and text[j] == "$" and not text[j - 1].isspace() and not (
                        j + 1 < n and text[j + 1].isdigit()):
                    maths.append((text[i + 1 : j], False))
                    out.append(f"MATHXPLACEHOLDER{len(maths) - 1}X")
                    i = j + 1
                    continue
        out.append(ch)
        i += 1
    return "".join(out), maths


def latex_to_mathml(latex: str, display: bool = False) -> str:
    """MathML for a LaTeX fragment; ValueError for what latex2mathml does not know."""
    from latex2mathml.converter import convert

    try:
        mathml = convert(latex, display="block" if display else "inline")
    except Exception as exc:  # latex2mathml raises its own exception types
        raise ValueError(f"cannot convert ${latex}$: {exc}") from None
    unknown = re.findall(r"<m[io][^>]*>(\\[A-Za-z]+)</m[io]>", mathml)
    if unknown:
        raise ValueError(f"unknown LaTeX command {unknown[0]} in ${latex}$")
    return mathml


def _markdown_html(text: str) -> str:
    try:
        from markdown_it import MarkdownIt
    except ImportError:  # pragma: no cover - markdown-it-py comes with viser (rich)
        return _minimal_markdown(text)
    md = MarkdownIt("commonmark", {"html": False, "linkify": False, "typographer": False})
    md.enable("table")
    md.enable("strikethrough")
    return md.render(text)


def _inline(text: str) -> str:
    t = html.escape(text, quote=False)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    t = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", t)
    t = re.sub(r"(?<![*\w])\*([^*]+)\*(?!\*)", r"<em>\1</em>", t)
    return re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", r'<a href="\2">\1</a>', t)


def _minimal_markdown(text: str) -> str:  # pragma: no cover - fallback only
    """Headings, paragraphs, lists and code blocks: enough to read a lesson."""
    out: list[str] = []
    para: list[str] = []
    lst: str | None = None
    code: list[str] | None = None

    def flush() -> None:
        nonlocal lst
        if para:
            out.append(f"<p>{_inline(' '.join(para))}</p>")
            para.clear()
        if lst:
            out.append(f"</{lst}>")
            lst = None

    for line in text.splitlines():
        if code is not None:
            if _FENCE.match(line):
                out.append("<pre><code>" + html.escape("\n".join(code)) + "</code></pre>")
                code = None
            else:
                code.append(line)
            continue
        if _FENCE.match(line):
            flush()
            code = []
            continue
        m = re.match(r"^(#{1,6})\s+(.*)", line)
        item = re.match(r"^\s*([-*]|\d+\.)\s+(.*)", line)
        if m:
            flush()
            level = len(m.group(1))
            out.append(f"<h{level}>{_inline(m.group(2))}</h{level}>")
        elif item:
            if para:
                out.append(f"<p>{_inline(' '.join(para))}</p>")
                para.clear()
            kind = "ol" if item.group(1)[0].isdigit() else "ul"
            if lst != kind:
                if lst:
                    out.append(f"</{lst}>")
                out.append(f"<{kind}>")
                lst = kind
            out.append(f"<li>{_inline(item.group(2))}</li>")
        elif not line.strip():
            flush()
        else:
            para.append(line.strip())
    flush()
    return "\n".join(out) + "\n"


def render_markdown(text: str) -> str:
    """Markdown with LaTeX ($…$ inline, $$…$$ display) → HTML with MathML.

    ValueError (with the offending fragment) for math that does not convert.
    """
    source, maths = _split_math(text)
    rendered = _markdown_html(source)
    for k, (latex, display) in enumerate(maths):
        mathml = latex_to_mathml(latex, display)
        if display:
            # a display equation alone on its line becomes its own block
            rendered = rendered.replace(f"<p>MATHXPLACEHOLDER{k}X</p>",
                                        f'<div class="math-display">{mathml}</div>')
        rendered = rendered.replace(f"MATHXPLACEHOLDER{k}X", mathml)
    return rendered


# ------------------------------------------------------------------ validation


def _string(value: Any, key: str, file: str, allow_empty: bool = False) -> str:
    if not isinstance(value, str) or (not allow_empty and not value.strip()):
        raise ConfigError(key, f"must be a non-empty string, got {value!r}", file)
    return value


def _strings(value: Any, key: str, file: str) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
        raise ConfigError(key, f"must be a list of strings, got {value!r}", file)
    return list(value)


def _number(value: Any, key: str, file: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
            float(value)):
        raise ConfigError(key, f"must be a finite number, got {value!r}", file)
    return float(value)


def _tables(value: Any, key: str, file: str) -> list[dict[str, Any]]:
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise ConfigError(key, f"must be an array of tables [[{key}]]", file)
    return value


def _unknown(table: Mapping[str, Any], allowed: set[str], key: str, file: str) -> None:
    for name in table:
        if name not in allowed:
            raise ConfigError(f"{key}.{name}", f"unknown key; valid: {sorted(allowed)}", file)


def _render(text: str, key: str, file: str) -> str:
    try:
        return render_markdown(text)
    except ValueError as exc:
        raise ConfigError(key, str(exc), file) from None


def _control(spec: dict[str, Any], key: str, file: str, scenario: Scenario) -> Control:
    _unknown(spec, CONTROL_KEYS, key, file)
    target = _string(spec.get("key"), f"{key}.key", file)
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
    control = Control(key=target, label=_string(spec.get("label", target), f"{key}.label",
                                                file),
                      kind="number" if kind in ("float", "gain", "int") else kind,
                      value=value, unit=fspec.unit,
                      help=_string(spec.get("help", fspec.doc), f"{key}.help", file, True),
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
    from .scenario import SCHEMA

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
    _unknown(spec, TASK_KEYS, key, file)
    title = _string(spec.get("title"), f"{key}.title", file)
    task = Task(title=title, name=_string(spec.get("name", _slug(title)), f"{key}.name", file),
                text=_string(spec.get("text", ""), f"{key}.text", file, True),
                answer=_string(spec.get("answer", ""), f"{key}.answer", file, True))
    if not _SLUG.match(task.name):
        raise ConfigError(f"{key}.name", f"must be a slug (a-z, 0-9, -), got {task.name!r}",
                          file)
    for which in ("checks", "fails", "passes"):
        names = _strings(spec.get(which, []), f"{key}.{which}", file)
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
    if render:
        task.html = _render(task.text, f"{key}.text", file)
        task.answer_html = _render(task.answer, f"{key}.answer", file)
    return task


def validate_lesson_table(table: Any, scenario: Scenario, file: str,
                          folder: Path | None = None, render: bool = True
                          ) -> dict[str, Any]:
    """Check a ``[lesson]`` table against its scenario; return its parts, parsed.

    ``file`` names lesson.toml in every error; the text file is read from ``folder``.
    """
    if not isinstance(table, dict) or not table:
        raise ConfigError("lesson", "a lesson needs a [lesson] table with at least "
                          "'summary' (see lessons/README.md)", file)
    _unknown(table, LESSON_KEYS, "lesson", file)
    out: dict[str, Any] = {
        "summary": _string(table.get("summary"), "lesson.summary", file),
        "paper": _string(table.get("paper", ""), "lesson.paper", file, True),
        "tags": _strings(table.get("tags", []), "lesson.tags", file),
        "settings": table.get("settings", "listed"),
        "figures": _strings(table.get("figures", []), "lesson.figures", file),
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

    text_name = _string(table.get("text", "lesson.md"), "lesson.text", file)
    text_path = (folder or Path(file).parent) / text_name
    if not text_path.is_file():
        raise ConfigError("lesson.text", f"text file {text_name!r} not found beside the "
                          "lesson", file)
    out["text"] = text_path.read_text(encoding="utf-8")
    out["html"] = _render(out["text"], "text", str(text_path)) if render else ""

    controls, seen = [], set()
    for i, spec in enumerate(_tables(table.get("controls", []), "lesson.controls", file)):
        c = _control(spec, f"lesson.controls[{i}]", file, scenario)
        if c.key in seen:
            raise ConfigError(f"lesson.controls[{i}].key", f"{c.key!r} listed twice", file)
        seen.add(c.key)
        controls.append(c)
    out["controls"] = controls

    tasks, tnames = [], set()
    for i, spec in enumerate(_tables(table.get("tasks", []), "lesson.tasks", file)):
        task = _task(spec, f"lesson.tasks[{i}]", file, scenario, names, render)
        if task.name in tnames:
            raise ConfigError(f"lesson.tasks[{i}].name", f"{task.name!r} used twice (give "
                              "the task a name)", file)
        tnames.add(task.name)
        tasks.append(task)
    out["tasks"] = tasks

    plots = []
    for i, spec in enumerate(_tables(table.get("plots", []), "lesson.plots", file)):
        key = f"lesson.plots[{i}]"
        _unknown(spec, PLOT_KEYS, key, file)
        columns = _strings(spec.get("columns"), f"{key}.columns", file)
        if not columns:
            raise ConfigError(f"{key}.columns", "must name at least one column", file)
        for col in columns:
            try:
                parse_expression(col)
            except ValueError as exc:
                raise ConfigError(f"{key}.columns", str(exc), file) from None
        plots.append(Plot(title=_string(spec.get("title"), f"{key}.title", file),
                          columns=columns,
                          unit=_string(spec.get("unit", ""), f"{key}.unit", file, True)))
    out["plots"] = plots

    return out


# --------------------------------------------------------------------- loading


def _lesson_path(name_or_path: str | Path) -> Path:
    path = resolve_scenario_path(name_or_path)
    return path


def _lesson_name(path: Path) -> str:
    for name, p in available_scenarios().items():
        if p.resolve() == path.resolve():
            return name
    folder = path.parent.name
    head, _, tail = folder.partition("-")
    return tail if head.isdigit() and tail else folder


def _raw_lesson_table(path: Path) -> Any:
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("toml", f"malformed TOML: {exc}", str(path)) from None
    except OSError as exc:
        raise ConfigError("lesson", f"cannot read: {exc.strerror}", str(path)) from None
    return raw.get("lesson")


def load_lesson(name_or_path: str | Path, render: bool = True) -> Lesson:
    """A lesson by name (``paper-sim1``), folder or ``lesson.toml`` path, validated.

    ``render = False`` skips the Markdown/MathML rendering (for listing).
    """
    path = _lesson_path(name_or_path)
    file = str(path)
    scenario = load_scenario(path)  # validates the scenario part, names file and key
    table = _raw_lesson_table(path)  # [lesson] is never inherited through extends
    parts = validate_lesson_table(table, scenario, file, path.parent, render)
    return Lesson(
        name=_lesson_name(path), title=scenario.get("title") or _lesson_name(path),
        summary=parts["summary"], robot=scenario.get("robot"), folder=path.parent,
        scenario=scenario, text=parts["text"], html=parts["html"], paper=parts["paper"],
        tags=parts["tags"], settings=parts["settings"], figures=parts["figures"],
        controls=parts["controls"], tasks=parts["tasks"], plots=parts["plots"],
    )


def lesson_names() -> list[str]:
    """The shipped lessons' names, in folder order."""
    return list(available_scenarios())


def list_lessons() -> list[dict[str, Any]]:
    """[{name, title, robot, summary, path, paper, tags}] of every shipped lesson, in
    folder order.  A malformed lesson raises ConfigError naming its file and key."""
    out = []
    for name, path in available_scenarios().items():
        lesson = load_lesson(path, render=False)
        out.append({
            "name": name,
            "title": lesson.title,
            "robot": lesson.robot,
            "summary": lesson.summary,
            "path": str(path),
            "paper": lesson.paper,
            "tags": lesson.tags,
        })
    return out


def expected_outcome(task: Task, summary: Mapping[str, Any]) -> bool:
    """Whether a run (summary.json) shows what a preset task expects of it."""
    results = {c["name"]: bool(c.get("passed")) for c in summary.get("checks", [])}
    ok = all(not results.get(c, False) for c in task.fails)
    ok = ok and all(results.get(c, False) for c in task.passes)
    scope = task.checks or list(results)
    if task.expect == "pass":
        ok = ok and all(results.get(c, False) for c in scope)
    elif task.expect == "fail":
        ok = ok and not all(results.get(c, False) for c in scope)
    if task.status is not None:
        ok = ok and summary.get("status") == task.status
    return ok


def task_status(lesson: Lesson, summary: Mapping[str, Any], preset: str | None = None
                ) -> list[dict[str, Any]]:
    """[{name, title, kind, met}] per task for a run's summary (summary.json's dict,
    or at least its ``checks`` and ``status``).

    ``preset`` is the name of the preset task the run was made with (None: the lesson
    as it is).  A question is never met (None); a check task is met when its checks
    pass in a run without a preset; a preset task when a run with its preset shows the
    expected outcome (None while another preset, or none, is applied).
    """
    passed = {c["name"]: bool(c.get("passed")) for c in summary.get("checks", [])}
    out = []
    for task in lesson.tasks:
        met: bool | None
        if task.kind == "question":
            met = None
        elif task.kind == "check":
            met = None if preset else all(passed.get(c, False) for c in task.checks)
        else:
            met = expected_outcome(task, summary) if preset == task.name else None
        out.append({"name": task.name, "title": task.title, "kind": task.kind, "met": met})
    return out


# --------------------------------------------------------------------- figures


def plots_figure(plots: list[Plot], trace: Trace, title: str = "") -> Any:
    """The lesson's [[lesson.plots]] as stacked panels (one per plot)."""
    import plotly.graph_objects as go  # noqa: F401 - plotly is a dependency
    from plotly.subplots import make_subplots

    from .analysis import evaluate_expression

    rows = max(len(plots), 1)
    fig = make_subplots(rows=rows, cols=1, shared_xaxes=False, vertical_spacing=0.25 / rows,
                        subplot_titles=[p.title + (f" [{p.unit}]" if p.unit else "")
                                        for p in plots] or ["—"])
    if not len(trace):
        return fig
    data = trace.as_dict()
    step = max(int(math.ceil(len(data["t"]) / 4000)), 1)
    t = data["t"][::step]
    for r, plot in enumerate(plots, start=1):
        for col in plot.columns:
            try:
                y = evaluate_expression(col, data)[::step]
            except ValueError:
                continue
            fig.add_scatter(x=t, y=y, name=col, row=r, col=1, legendgroup=str(r))
        fig.update_xaxes(title_text="t [s]", row=r, col=1)
    fig.update_layout(title=title or "Lesson plots", height=320 * rows + 80,
                      template="plotly_white")
    return fig


REPORT_FIGURES: dict[str, Callable[[Trace, Scenario], Any]] = {
    "afe_bode": lambda trace, sc: bandwidth.bode_figure(trace, sc, "afe"),
    "force_bode": lambda trace, sc: bandwidth.bode_figure(trace, sc, "force"),
}


def report_figures(scenario: Scenario, trace: Trace) -> list[Any]:
    """Extra figures for a lesson's report.html: its plots, then its named figures.

    The hook for ``cli.write_outputs``: ``write_report(…, figures=report_figures(sim.scenario,
    trace))``.  A scenario without a valid [lesson] table gets no extra figure.
    """
    table = scenario.get("lesson") or {}
    if not isinstance(table, dict) or not table:
        return []
    file = scenario.source or scenario.name
    try:
        parts = validate_lesson_table(table, scenario, file,
                                      Path(scenario.source).parent if scenario.source
                                      else None, render=False)
    except ConfigError:
        return []
    figs = []
    if parts["plots"]:
        figs.append(plots_figure(parts["plots"], trace, scenario.get("title")))
    for name in parts["figures"]:
        figs.append(REPORT_FIGURES[name](trace, scenario))
    return figs


# ----------------------------------------------------------- lesson metrics


def gain_condition_metrics(trace: Trace, scenario: Any) -> dict[str, float]:
    """``gain_condition``: condition (12) as numbers a check can read.

    gain_condition_required_K_p (printed form), gain_condition_required_derived_K_p
    (analysis.gain_condition's (1 − Ξ̄Γ_F)² form), gain_condition_required_corrected_K_p
    (re-derived from (17)–(24): 2·max((1 − Ξ̄Γ_F)², (Ξ̄Γ_F)²)/K_F — the sign of (10),
    Λ² for Λ in (20), and the factor 2 of H = K_F − 2α²), gain_condition_margin = K_p /
    required, gain_condition_satisfied (1 or 0) — for the first force axis.
    """
    def expand_gain(value: Any, size: int, key: str) -> np.ndarray:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
        return arr if arr.size == size else np.full(size, float(arr[0]))

    nan = math.nan
    out = {"gain_condition_required_K_p": nan, "gain_condition_required_derived_K_p": nan,
           "gain_condition_required_corrected_K_p": nan, "gain_condition_margin": nan,
           "gain_condition_satisfied": nan}
    if scenario is None:
        return out
    axes = [c for c in ("x", "y", "z") if c in trace and f"{c}_des" in trace]
    force = [i for i, a in enumerate(axes) if f"f_{a}_des" in trace]
    if not force:
        return out
    g = scenario.get("gains")
    m, n_n = len(axes), len(force)
    gains = {"K_p": expand_gain(g["K_p"], m, "gains.K_p"),
             "Gamma_F": expand_gain(g["Gamma_F"], m, "gains.Gamma_F"),
             "Lambda": expand_gain(g["Lambda"], m, "gains.Lambda"),
             "K_F": expand_gain(g["K_F"], n_n, "gains.K_F")}
    probe = SimpleNamespace(scenario=scenario, gains=gains, force_axes=force, task_axes=axes)
    cond = gain_condition(probe)[0]
    xg = cond["xi_max"] * cond["Gamma_F"]
    corrected = (2.0 * max((1.0 - xg) ** 2, xg * xg) / cond["K_F"] if cond["K_F"] > 0
                 else math.inf)
    out.update(gain_condition_required_K_p=cond["required"],
               gain_condition_required_corrected_K_p=corrected,
               gain_condition_required_derived_K_p=cond["required_derived"],
               gain_condition_margin=cond["K_p"] / cond["required"] if cond["required"] > 0
               else math.inf,
               gain_condition_satisfied=1.0 if cond["satisfied"] else 0.0)
    return out


def estimate_runaway_metrics(trace: Trace, scenario: Any) -> dict[str, float]:
    """``estimate_runaway``: when max over axes of |F̂ − F| first exceeds 10, 100 and
    1000 N [s] (NaN: never), and its growth rate [1/s] between the 10 N and 1000 N
    crossings (the printed eq. (10) in the errata lesson)."""
    data = trace.as_dict() if len(trace) else {"t": np.zeros(0)}
    t = data["t"]
    err = np.zeros(len(t))
    for a in ("x", "y", "z"):
        if f"f_{a}_hat" in data:
            err = np.maximum(err, np.abs(data[f"f_{a}_hat"] - data[f"f_{a}"]))
    out = {}
    for thr in (10, 100, 1000):
        hit = np.nonzero(err > thr)[0]
        out[f"runaway_time_{thr}N_s"] = float(t[hit[0]]) if hit.size else math.nan
    t10, t1000 = out["runaway_time_10N_s"], out["runaway_time_1000N_s"]
    out["runaway_growth_rate_1_s"] = (math.log(100.0) / (t1000 - t10)
                                      if math.isfinite(t10) and math.isfinite(t1000)
                                      and t1000 > t10 else math.nan)
    return out


def first_contact_metrics(trace: Trace, scenario: Any) -> dict[str, float]:
    """``first_contact``: the time of the first contact with the environment [s] (NaN:
    never)."""
    data = trace.as_dict() if len(trace) else {"t": np.zeros(0)}
    if "contact" not in data or not len(data["t"]):
        return {"first_contact_s": math.nan}
    hit = np.nonzero(data["contact"] > 0.5)[0]
    return {"first_contact_s": float(data["t"][hit[0]]) if hit.size else math.nan}


def parameter_convergence_metrics(trace: Trace, scenario: Any) -> dict[str, float]:
    """``parameter_convergence``: for each adapted parameter k, the time after which
    φ̂_k stays within 2 % of its true value (``phi_<k>_settle_time_s``; NaN: not by the
    end) and the largest |φ̂_k − φ_k|/|φ_k| over the last 5 s (``phi_<k>_tail_rel_error``)."""
    data = trace.as_dict() if len(trace) else {"t": np.zeros(0)}
    t = data["t"]
    out: dict[str, float] = {}
    for col in list(data):
        if not (col.startswith("phi_") and col.endswith("_hat")):
            continue
        k = col[4:-4]
        hat, true = data[col], data[f"phi_{k}_true"]
        scale = np.maximum(np.abs(true), 1e-12)
        rel = np.abs(hat - true) / scale
        outside = np.nonzero(rel > 0.02)[0]
        if not outside.size:
            settle = 0.0
        elif outside[-1] == len(t) - 1:
            settle = math.nan
        else:
            settle = float(t[outside[-1] + 1])
        out[f"phi_{k}_settle_time_s"] = settle
        tail = t >= t[-1] - 5.0
        out[f"phi_{k}_tail_rel_error"] = float(rel[tail].max()) if tail.any() else math.nan
    return out


EXTRA_METRICS["gain_condition"] = gain_condition_metrics
EXTRA_METRICS["parameter_convergence"] = parameter_convergence_metrics
EXTRA_METRICS["estimate_runaway"] = estimate_runaway_metrics
EXTRA_METRICS["first_contact"] = first_contact_metrics
