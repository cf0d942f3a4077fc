"""The lesson format: folders ``lessons/<nn>-<slug>/`` with ``lesson.toml`` (a scenario plus a
``[lesson]`` table and ``[[checks]]``) and ``lesson.md`` (the text for the student).

The format is documented for instructors in ``lessons/README.md``; in short::

    [lesson]
    summary  = "one line for the lesson picker"          # required
    text     = "lesson.md"                               # Markdown + LaTeX ($…$, $$…$$)
    paper    = "Section 5, Simulation 1, Fig. 6"         # where it is in the paper
    tags     = ["paper", "force control"]
    objectives    = ["explain why …", "predict …"]       # the course layer (optional):
    prerequisites = ["virtual-spring", "Lyapunov stability"]  # lessons or concepts
    minutes  = 20                                        # time in class
    level    = "core"                                    # introductory | core | advanced
    settings = "listed"        # the lab shows only [[lesson.controls]]; "all": every key
    figures  = ["afe_bode"]    # extra report figures (REPORT_FIGURES)

    [[lesson.controls]]        # a slider / toggle / menu in the lab, or a locked value
    key = "gains.K_F"; label = "K_F"; min = 1e-3; max = 2e-2; scale = "log"; locked = false

    [[lesson.tasks]]           # what the student does; met when all its checks pass
    title = "…"; text = "…"; checks = ["force tracking"]; answer = "…"

    [[lesson.tasks]]           # predict–observe–explain: graded against the run's metric
    title = "…"; text = "…"; answer = "…"; reveal = "attempt"   # | "always" | "instructor"
    predict = { metric = "force_loop_bandwidth_rad_s", unit = "rad/s", rel_tol = 0.15 }

    [[lesson.tasks]]           # a task with a preset: overrides the lab applies on request,
    title = "…"; text = "…"    # and the outcome the lesson expects (the tests verify it)
    set = { "controller.force_update" = "printed" }
    fails = ["force tracking"]; passes = []; status = "diverged"   # or: expect = "fail"

    [[lesson.plots]]           # live plots in the lab, a panel in the report
    title = "…"; columns = ["f_x_des", "f_x_hat", "f_x"]; unit = "N"

:class:`Lesson` and its :class:`Control`, :class:`Task` and :class:`Plot` are a lesson
as the lab and the tests see it; the key sets below are the format's vocabulary.
:func:`~afe_lab.course.validation.validate_lesson_table` checks a ``[lesson]`` table (a
:class:`~afe_lab.errors.ConfigError` names the file and the key) and renders its texts to
HTML with MathML (:mod:`.markdown`); :mod:`.catalog` finds and loads lessons.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ..config.scenario import Scenario
from ..errors import ConfigError
from .prediction import Prediction

#: The keys of ``[lesson]``, of one ``[[lesson.controls]]``, ``[[lesson.tasks]]`` and
#: ``[[lesson.plots]]``.
LESSON_KEYS = {"summary", "text", "paper", "tags", "settings", "figures", "controls",
               "tasks", "plots", "objectives", "prerequisites", "minutes", "level"}
CONTROL_KEYS = {"key", "label", "min", "max", "step", "scale", "locked", "help"}
TASK_KEYS = {"name", "title", "text", "checks", "answer", "set", "expect", "fails", "passes",
             "status", "predict", "reveal"}
PLOT_KEYS = {"title", "columns", "unit"}
#: The values of a task's ``expect``, of ``[lesson] settings``, of a control's ``scale``.
EXPECTS = ("pass", "fail")
SETTINGS = ("listed", "all")
SCALES = ("linear", "log")
#: The values of ``[lesson] level`` and of a task's ``reveal`` (when its answer is shown:
#: with the task, after the student's attempt — prediction and run —, or only when the
#: instructor reveals it in class).
LEVELS = ("introductory", "core", "advanced")
REVEALS = ("always", "attempt", "instructor")
#: The instructor's file beside each lesson: never read by the student-facing loaders.
INSTRUCTOR_NOTES = "instructor.md"
#: The schema kinds an editable control may have (any kind may be shown locked).
CONTROL_KINDS = ("float", "gain", "int", "bool", "choice")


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

    Any kind may also ask for a prediction (``predict``, :mod:`.prediction`) before the run,
    graded against the run it is about (the lesson's, or its preset's);
    ``reveal`` says when its answer is shown (:data:`REVEALS`).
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
    predict: Prediction | None = None
    reveal: str = "attempt"

    @property
    def kind(self) -> str:
        return "preset" if self.preset else ("check" if self.checks else "question")


@dataclass
class Plot:
    """A live plot in the lab (a panel of the report): trace columns or expressions."""

    title: str
    columns: list[str]
    unit: str = ""


@dataclass
class Lesson:
    """A loaded, validated lesson: its scenario, text (``html`` with MathML) and what the
    lab shows (controls, tasks, plots); :func:`~afe_lab.course.catalog.load_lesson`."""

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
    objectives: list[str] = field(default_factory=list)
    objectives_html: list[str] = field(default_factory=list)
    prerequisites: list[str] = field(default_factory=list)
    minutes: int | None = None
    level: str = ""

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

    @property
    def predict_tasks(self) -> list[Task]:
        """The tasks that ask for a prediction, in order."""
        return [t for t in self.tasks if t.predict is not None]

    def to_dict(self) -> dict[str, Any]:
        """Everything but the scenario object, JSON-serialisable (for the lab).

        It holds every answer and the conditions that grade each choice: what a student's
        browser gets is :func:`~afe_lab.course.grading.student_view`.  The instructor notes are
        never part of it (:func:`~afe_lab.course.instructor.load_instructor_notes`)."""
        out = asdict(self)
        out.pop("scenario")
        out["folder"] = str(self.folder)
        out["checks"] = self.checks
        for task, d in zip(self.tasks, out["tasks"], strict=True):
            d["kind"] = task.kind
        return out
