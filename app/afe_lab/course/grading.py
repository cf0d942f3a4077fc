"""Grading a lesson's tasks against runs: each prediction against the run it is about,
each check task against its checks, each preset task against its expected outcome, and
when each answer may be shown.

The lab calls :func:`grade_predictions` with the live run's summary and the student's
predictions; ``afe-lab run LESSON --worksheet`` with the runs it made and a predictions
file (:func:`load_predictions`).  A task without a preset is about the lesson's own run;
a task with a preset about the run with that preset.
"""

from __future__ import annotations

import json
import tomllib
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .catalog import expected_outcome
from .lesson import Lesson, Task
from .prediction import format_number, is_right, observe, parse_answer

#: A key of a predictions file that is not a task: the student's name.
STUDENT_KEY = "student"
#: The largest predictions file read [bytes].
MAX_PREDICTIONS_BYTES = 256 * 1024


def answer_revealed(task: Task, attempted: bool, revealed: Collection[str] = ()) -> bool:
    """Whether a student may see ``task``'s answer: ``reveal = "always"``; ``"attempt"``
    once the student has attempted it (predicted, where it asks for a prediction, and
    run it); ``"instructor"`` once the instructor has revealed it (``revealed`` holds
    task names)."""
    if task.reveal == "always":
        return True
    if task.reveal == "attempt":
        return attempted or task.name in revealed
    return task.name in revealed


def student_view(lesson: Lesson, attempted: Collection[str] = (),
                 revealed: Collection[str] = ()) -> dict[str, Any]:
    """The lesson as a student's browser may see it (:meth:`Lesson.to_dict` minus what
    would give answers away): the answer of a task not yet revealed
    (:func:`answer_revealed`; ``attempted`` names the tasks the student has attempted)
    is blanked (with, for a predict task, its preset's expected outcome), and a choice's
    options keep their labels but not the conditions that decide them (those are the
    answer key).  The lab grades with the :class:`Lesson` it keeps on the server."""
    out = lesson.to_dict()
    for task, d in zip(lesson.tasks, out["tasks"], strict=True):
        shown = answer_revealed(task, task.name in attempted, revealed)
        d["answer_revealed"] = shown
        d["has_answer"] = bool(task.answer.strip())
        if not shown:
            d["answer"] = d["answer_html"] = ""
            if task.predict is not None:  # a preset's expected outcome is an answer too
                d["fails"], d["passes"], d["status"], d["expect"] = [], [], None, None
        pred = d.get("predict")
        if pred and pred.get("kind") == "choice":
            pred["options"] = [{"label": o["label"], "key": task.predict.option_key(i)}
                               for i, o in enumerate(pred["options"])] if task.predict \
                else []
    return out


def parse_predictions(raw: Mapping[str, Any], lesson: Lesson, file: str | None = None
                      ) -> tuple[dict[str, float | str], str | None]:
    """({task name: prediction}, student name or None) from a mapping of task names to
    what the student predicted (a number, "200 rad/s", an option's letter or label).

    Every key must name a task of ``lesson`` with a ``predict``; ConfigError otherwise."""
    if not isinstance(raw, Mapping):
        raise ConfigError("predictions", "must be a table of task names to predictions",
                          file)
    student = raw.get(STUDENT_KEY)
    if student is not None and (not isinstance(student, str) or len(student) > 200):
        raise ConfigError(STUDENT_KEY, f"must be a name (a string), got {student!r}", file)
    tasks = {t.name: t for t in lesson.predict_tasks}
    out: dict[str, float | str] = {}
    for name, value in raw.items():
        if name == STUDENT_KEY:
            continue
        if name not in tasks:
            raise ConfigError(str(name), f"lesson {lesson.name!r} has no task {name!r} that "
                              f"asks for a prediction; tasks: {sorted(tasks)}", file)
        pred = tasks[name].predict
        if pred is not None:
            out[name] = parse_answer(pred, value, str(name), file)
    return out, student


def load_predictions(path: str | Path, lesson: Lesson) -> tuple[dict[str, float | str],
                                                                 str | None]:
    """A student's predictions file (``.toml`` or ``.json``): ``task-name = value`` per
    predicted task, optionally ``student = "name"``; see :func:`parse_predictions`."""
    path = Path(path)
    file = str(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError("predictions", f"cannot read: {exc.strerror}", file) from None
    if len(data) > MAX_PREDICTIONS_BYTES:
        raise ConfigError("predictions", f"file too large ({len(data)} bytes)", file)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError("predictions", "not a UTF-8 text file", file) from None
    if path.suffix == ".json":
        try:
            raw = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError("predictions", f"malformed JSON: {exc}", file) from None
    elif path.suffix == ".toml":
        try:
            raw = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError("predictions", f"malformed TOML: {exc}", file) from None
    else:
        raise ConfigError("predictions", "must be a .toml or .json file", file)
    return parse_predictions(raw, lesson, file)


def _check_results(summary: Mapping[str, Any] | None, names: list[str]
                   ) -> list[dict[str, Any]]:
    if summary is None:
        return []
    by_name = {c["name"]: c for c in summary.get("checks") or []}
    return [{"name": n, "passed": bool(by_name.get(n, {}).get("passed")),
             "value": by_name.get(n, {}).get("value")} for n in names]


def _prediction_text(task: Task, value: float | str | None) -> str:
    pred = task.predict
    if value is None or pred is None:
        return "—"
    if pred.kind == "choice":
        labels = [o.label for o in pred.options]
        if value not in labels:
            return str(value)
        return f"({pred.option_key(labels.index(str(value)))}) {value}"
    return format_number(float(value), pred.unit)


def grade_task(task: Task, summary: Mapping[str, Any] | None,
               prediction: float | str | None = None, revealed: Collection[str] = ()
               ) -> dict[str, Any]:
    """One task against the run it is about (``summary``: None when it was not run).

    Keys: name, title, kind (the task's), predict ("number" | "choice" | None), run (""
    or the preset), prediction, prediction_text, observed, observed_text, unit,
    tolerance, source, correct (True | False | None), status ("right", "wrong", "no
    prediction", "not run", "not measured", "met", "not met", "—"), message, checks
    (those the task names, with their results), answer, answer_html, revealed.
    """
    pred = task.predict
    out: dict[str, Any] = {
        "name": task.name, "title": task.title, "kind": task.kind,
        "predict": pred.kind if pred else None, "run": task.name if task.preset else "",
        "prediction": prediction, "prediction_text": _prediction_text(task, prediction),
        "observed": None, "observed_text": "—", "unit": pred.unit if pred else "",
        "tolerance": pred.tolerance_text() if pred and pred.kind == "number" else "",
        "source": pred.source if pred else "", "correct": None, "status": "—",
        "message": "",
        "checks": _check_results(summary, task.checks or [*task.fails, *task.passes]),
        "options": [o.label for o in pred.options] if pred and pred.kind == "choice" else [],
    }
    if summary is None:
        out["status"] = "not run"
        out["message"] = (f"run the lesson with the preset {task.name!r}" if task.preset
                          else "run the lesson")
    elif pred is not None:
        seen = observe(pred, summary)
        out["observed"], out["observed_text"] = seen.value, seen.text
        if seen.value is None:
            out["status"], out["message"] = "not measured", seen.problem
        elif prediction is None:
            out["status"] = "no prediction"
        else:
            out["correct"] = is_right(pred, prediction, seen)
            out["status"] = "right" if out["correct"] else "wrong"
    elif task.kind == "check":
        met = all(c["passed"] for c in out["checks"])
        out["status"], out["correct"] = ("met" if met else "not met"), None
    elif task.kind == "preset":
        out["status"] = "met" if expected_outcome(task, summary) else "not met"
    attempted = summary is not None and (pred is None or prediction is not None)
    out["revealed"] = answer_revealed(task, attempted, revealed)
    out["answer"] = task.answer if out["revealed"] else ""
    out["answer_html"] = task.answer_html if out["revealed"] else ""
    out["has_answer"] = bool(task.answer.strip())
    return out


def grade_predictions(lesson: Lesson, summary: Mapping[str, Any] | None,
                      predictions: Mapping[str, Any] | None = None, *,
                      preset_runs: Mapping[str, Mapping[str, Any]] | None = None,
                      revealed: Collection[str] = ()) -> list[dict[str, Any]]:
    """Every task of ``lesson`` graded (:func:`grade_task`), in order.

    ``summary`` is the run of the lesson as it is (summary.json's dict; None if not run);
    ``preset_runs`` maps a preset task's name to the run made with its preset;
    ``predictions`` maps task names to what the student predicted, as typed (a number,
    "200 rad/s", an option's letter or label — :func:`parse_predictions` checks them:
    ConfigError naming the task for a bad one, so untrusted input is safe here);
    ``revealed`` names the tasks whose answers the instructor has revealed.
    """
    preset_runs = preset_runs or {}
    parsed, _ = parse_predictions(predictions or {}, lesson)
    return [grade_task(t, preset_runs.get(t.name) if t.preset else summary,
                       parsed.get(t.name), revealed) for t in lesson.tasks]


def score(grades: list[dict[str, Any]]) -> dict[str, int]:
    """{right, wrong, unanswered, undecided, predictions}: the predictions' tally."""
    tally = {"right": 0, "wrong": 0, "unanswered": 0, "undecided": 0, "predictions": 0}
    for g in grades:
        if g["predict"] is None:
            continue
        tally["predictions"] += 1
        if g["status"] == "right":
            tally["right"] += 1
        elif g["status"] == "wrong":
            tally["wrong"] += 1
        elif g["prediction"] is None:
            tally["unanswered"] += 1
        else:
            tally["undecided"] += 1
    return tally
