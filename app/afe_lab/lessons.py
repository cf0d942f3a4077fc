"""Lessons: folders ``lessons/<nn>-<slug>/`` with ``lesson.toml`` (a scenario plus a
``[lesson]`` table) and ``lesson.md`` (the text for the student)."""

from __future__ import annotations

from typing import Any

from .scenario import available_scenarios, load_scenario


def list_lessons() -> list[dict[str, Any]]:
    """[{name, title, robot, summary, path}] of every shipped lesson, in folder order."""
    out = []
    for name, path in available_scenarios().items():
        scenario = load_scenario(path)
        lesson = scenario.get("lesson") or {}
        out.append({
            "name": name,
            "title": scenario.get("title") or name,
            "robot": scenario.get("robot"),
            "summary": lesson.get("summary") or scenario.get("description"),
            "path": str(path),
        })
    return out
