"""The recommended path through the lessons: ``lessons/course.toml``, validated.

The file is an ordered list of parts (pre-lab, lab, homework, advanced …), each an
ordered list of steps — a lesson by name, or an activity done without the lab (a
derivation by hand, a discussion)::

    title   = "Sensorless force control: a two-hour lab"
    summary = "…"

    [[parts]]
    name  = "pre-lab"                       # a slug
    title = "Before the lab, by hand"
    text  = "What to bring to the lab."     # Markdown (optional)

    [[parts.steps]]
    activity = "Derive the sign of eq. (10) from the Lyapunov function (16)"
    minutes  = 30

    [[parts.steps]]
    lesson  = "virtual-spring"              # a lesson's name (afe-lab lessons)
    minutes = 20                            # default: the lesson's [lesson] minutes
    mode    = "discussion"                  # hands-on (default) | discussion | reading
    note    = "…"                           # one line for the picker (optional)

Every named lesson must exist and appear once.  :func:`course_path` is what the lab's
lesson picker and ``afe-lab lessons`` show: the parts with each step's lesson title,
minutes and level, and the lessons the path leaves out.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ..config.table_checks import refuse_unknown, string_value, table_list
from ..errors import ConfigError
from ..resources import lessons_dir
from .catalog import list_lessons

#: The file beside the lessons' folders.
COURSE_FILE = "course.toml"
COURSE_KEYS = {"title", "summary", "parts"}
PART_KEYS = {"name", "title", "text", "steps"}
STEP_KEYS = {"lesson", "activity", "minutes", "mode", "note"}
MODES = ("hands-on", "discussion", "reading")
_SLUG = re.compile(r"^[a-z0-9][a-z0-9-]*$")


@dataclass
class CourseStep:
    """One step of a part: a lesson (``kind`` "lesson", with what the picker shows of
    it) or an activity without the lab (``kind`` "activity")."""

    kind: str
    title: str
    minutes: int | None = None
    mode: str = "hands-on"
    note: str = ""
    lesson: str = ""
    summary: str = ""
    level: str = ""
    robot: str = ""
    objectives: list[str] = field(default_factory=list)


@dataclass
class CoursePart:
    """A part of the path (pre-lab, lab, homework, advanced …)."""

    name: str
    title: str
    text: str = ""
    steps: list[CourseStep] = field(default_factory=list)

    @property
    def minutes(self) -> int:
        """The part's planned time: the sum of its steps' minutes [min]."""
        return sum(s.minutes or 0 for s in self.steps)

    @property
    def lessons(self) -> list[str]:
        return [s.lesson for s in self.steps if s.kind == "lesson"]


@dataclass
class CoursePath:
    """The recommended path: its parts in order, and the shipped lessons it leaves out
    (``unlisted``, in folder order)."""

    title: str
    summary: str
    parts: list[CoursePart]
    unlisted: list[str]
    file: str = ""

    @property
    def lessons(self) -> list[str]:
        """Every lesson of the path, in the path's order."""
        return [name for part in self.parts for name in part.lessons]

    def part_of(self, lesson: str) -> str | None:
        """The name of the part a lesson belongs to (None when the path leaves it out)."""
        for part in self.parts:
            if lesson in part.lessons:
                return part.name
        return None

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable, for the lab's picker: parts (with their minutes) and steps."""
        out = asdict(self)
        for part, d in zip(self.parts, out["parts"], strict=True):
            d["minutes"] = part.minutes
        return out


def _step(spec: dict[str, Any], key: str, file: str, lessons: Mapping[str, dict[str, Any]]
          ) -> CourseStep:
    refuse_unknown(spec, STEP_KEYS, key, file)
    which = [k for k in ("lesson", "activity") if k in spec]
    if len(which) != 1:
        raise ConfigError(key, "a step is either lesson = \"<name>\" or activity = \"<what "
                          "to do>\"", file)
    minutes = spec.get("minutes")
    if minutes is not None and (isinstance(minutes, bool) or not isinstance(minutes, int)
                                or not 1 <= minutes <= 600):
        raise ConfigError(f"{key}.minutes", f"must be a whole number of minutes in [1, 600], "
                          f"got {minutes!r}", file)
    mode = spec.get("mode", "hands-on")
    if mode not in MODES:
        raise ConfigError(f"{key}.mode", f"must be one of {list(MODES)}, got {mode!r}", file)
    note = string_value(spec.get("note", ""), f"{key}.note", file, allow_empty=True)
    if "activity" in spec:
        return CourseStep(kind="activity", title=string_value(spec["activity"], f"{key}.activity",
                                                         file),
                          minutes=minutes, mode=mode, note=note)
    name = string_value(spec["lesson"], f"{key}.lesson", file)
    if name not in lessons:
        raise ConfigError(f"{key}.lesson", f"no lesson named {name!r}; lessons: "
                          f"{list(lessons)}", file)
    les = lessons[name]
    return CourseStep(kind="lesson", title=les["title"],
                      minutes=minutes if minutes is not None else les["minutes"], mode=mode,
                      note=note, lesson=name, summary=les["summary"], level=les["level"],
                      robot=les["robot"] or "", objectives=list(les["objectives"]))


def parse_course(raw: Any, file: str, lessons: list[dict[str, Any]]) -> CoursePath:
    """A course file's table, validated against ``lessons`` (:func:`list_lessons`)."""
    if not isinstance(raw, dict):
        raise ConfigError("course", "must be a table", file)
    refuse_unknown(raw, COURSE_KEYS, "", file)
    by_name = {les["name"]: les for les in lessons}
    parts, seen_parts, placed = [], set(), {}
    for i, spec in enumerate(table_list(raw.get("parts", []), "parts", file)):
        key = f"parts[{i}]"
        refuse_unknown(spec, PART_KEYS, key, file)
        name = string_value(spec.get("name"), f"{key}.name", file)
        if not _SLUG.match(name):
            raise ConfigError(f"{key}.name", f"must be a slug (a-z, 0-9, -), got {name!r}",
                              file)
        if name in seen_parts:
            raise ConfigError(f"{key}.name", f"part {name!r} listed twice", file)
        seen_parts.add(name)
        part = CoursePart(name=name, title=string_value(spec.get("title", name), f"{key}.title",
                                                  file),
                          text=string_value(spec.get("text", ""), f"{key}.text", file, True))
        steps = table_list(spec.get("steps", []), f"{key}.steps", file)
        if not steps:
            raise ConfigError(f"{key}.steps", "a part needs at least one step", file)
        for j, step_spec in enumerate(steps):
            step = _step(step_spec, f"{key}.steps[{j}]", file, by_name)
            if step.kind == "lesson":
                if step.lesson in placed:
                    raise ConfigError(f"{key}.steps[{j}].lesson", f"{step.lesson!r} is "
                                      f"already in the path ({placed[step.lesson]})", file)
                placed[step.lesson] = f"{key}.steps[{j}]"
            part.steps.append(step)
        parts.append(part)
    if not parts:
        raise ConfigError("parts", "a course needs at least one part", file)
    return CoursePath(title=string_value(raw.get("title", "Course"), "title", file),
                      summary=string_value(raw.get("summary", ""), "summary", file, True),
                      parts=parts, file=file,
                      unlisted=[les["name"] for les in lessons if les["name"] not in placed])


def course_path(file: str | Path | None = None) -> CoursePath:
    """The recommended path (``lessons/course.toml`` by default), validated against the
    shipped lessons: what the lab's lesson picker and ``afe-lab lessons`` show."""
    path = Path(file) if file is not None else lessons_dir() / COURSE_FILE
    name = str(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError("course", f"cannot read: {exc.strerror}", name) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("toml", f"malformed TOML: {exc}", name) from None
    return parse_course(raw, name, list_lessons())
