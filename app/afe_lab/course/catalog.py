"""Lessons: finding them (the folders of the shipped ``lessons/``), loading them (scenario
+ ``[lesson]`` table + text) and judging a run against their tasks.

What a lesson may name is fixed, whatever was imported before: its metrics and figures
are looked up in the explicit tables :data:`~afe_lab.analysis.registry.EXTRA_METRICS`
and :data:`~afe_lab.report.figures.REPORT_FIGURES` (:mod:`.validation`).
"""

from __future__ import annotations

import copy
import hashlib
import os
import threading
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..config.scenario import available_scenarios, load_scenario, resolve_scenario_path
from ..errors import ConfigError
from .lesson import Lesson, Task
from .validation import validate_lesson_table


def _lesson_name(path: Path) -> str:
    """The name a lesson is called by: ``<name>`` of its folder ``<nn>-<name>``."""
    for name, p in available_scenarios().items():
        if p.resolve() == path.resolve():
            return name
    folder = path.parent.name
    head, _, tail = folder.partition("-")
    return tail if head.isdigit() and tail else folder


def _raw_lesson_table(path: Path) -> Any:
    """The file's own ``[lesson]`` table (None without one)."""
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("toml", f"malformed TOML: {exc}", str(path)) from None
    except OSError as exc:
        raise ConfigError("lesson", f"cannot read: {exc.strerror}", str(path)) from None
    return raw.get("lesson")


#: lessons kept loaded (:func:`load_lesson`), the oldest out first
KEPT_LESSONS = 128
#: (lesson.toml resolved, render) -> (the files it was read from, their stamp, the lesson)
_loaded: dict[tuple[str, bool], tuple[list[Path], tuple[Any, ...], Lesson]] = {}
_loaded_lock = threading.Lock()


def _stamp(sources: list[Path], folder: Path) -> tuple[Any, ...] | None:
    """What a loaded lesson depends on: its TOML files (``extends`` included), every file
    of its folder (the text), each by its bytes (a file's time is coarser than an edit),
    and the names of the shipped lessons (prerequisites); None when a file cannot be
    read."""
    try:
        files = [(str(p), _file_stamp(p)) for p in sources]
        with os.scandir(folder) as entries:
            here = sorted((e.name, _file_stamp(Path(e.path))) for e in entries if e.is_file())
    except OSError:
        return None
    return tuple(files), tuple(here), tuple(available_scenarios())


def _file_stamp(path: Path) -> Any:
    """A small file's digest; a large one's size and time."""
    st = path.stat()
    if st.st_size > 1 << 20:
        return st.st_size, st.st_mtime_ns
    return hashlib.blake2b(path.read_bytes(), digest_size=16).digest()


def load_lesson(name_or_path: str | Path, render: bool = True) -> Lesson:
    """A lesson by name (``paper-sim1``), folder or ``lesson.toml`` path, validated.

    ``render = False`` skips the Markdown/MathML rendering (for listing).  A lesson whose
    files have not changed since it was last loaded is not read again (a copy of it is
    returned): the lab loads its lesson for every student who opens it (0.13 s each).
    """
    path = resolve_scenario_path(name_or_path)
    key = (str(path.resolve()), bool(render))
    with _loaded_lock:
        kept = _loaded.get(key)
    if kept is not None and _stamp(kept[0], path.parent) == kept[1]:
        return copy.deepcopy(kept[2])
    sources: list[Path] = []
    lesson = _read_lesson(path, render, sources)
    stamp = _stamp(sources, path.parent)
    if stamp is not None:
        with _loaded_lock:
            if len(_loaded) >= KEPT_LESSONS and key not in _loaded:
                del _loaded[next(iter(_loaded))]  # the oldest
            _loaded[key] = (sources, stamp, copy.deepcopy(lesson))
    return lesson


def _read_lesson(path: Path, render: bool, sources: list[Path]) -> Lesson:
    file = str(path)
    # validates the scenario part, names file and key
    scenario = load_scenario(path, sources=sources)
    table = _raw_lesson_table(path)  # [lesson] is never inherited through extends
    parts = validate_lesson_table(table, scenario, file, path.parent, render)
    return Lesson(
        name=_lesson_name(path), title=scenario.get("title") or _lesson_name(path),
        summary=parts["summary"], robot=scenario.get("robot"), folder=path.parent,
        scenario=scenario, text=parts["text"], html=parts["html"], paper=parts["paper"],
        tags=parts["tags"], settings=parts["settings"], figures=parts["figures"],
        controls=parts["controls"], tasks=parts["tasks"], plots=parts["plots"],
        objectives=parts["objectives"], objectives_html=parts["objectives_html"],
        prerequisites=parts["prerequisites"], minutes=parts["minutes"], level=parts["level"],
    )


def lesson_names() -> list[str]:
    """The shipped lessons' names, in folder order."""
    return list(available_scenarios())


def list_lessons() -> list[dict[str, Any]]:
    """[{name, title, robot, summary, path, paper, tags, objectives, prerequisites,
    minutes, level}] of every shipped lesson, in folder order.  A malformed lesson raises
    ConfigError naming its file and key."""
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
            "objectives": lesson.objectives,
            "prerequisites": lesson.prerequisites,
            "minutes": lesson.minutes,
            "level": lesson.level,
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

