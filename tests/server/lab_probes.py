"""Functions a test asks every lab process to run (``MultiLab.call``): module-level, so
that they are pickled by name (the lab processes import this module: the test puts
tests/server on their PYTHONPATH)."""

from __future__ import annotations

from typing import Any


def student_settings(lab: Any, key: str) -> list[tuple[str, Any]]:
    """``(lesson, value of key)`` of every student session of the lab process."""
    from afe_lab.server.class_board import student_sessions

    return [(lab.lesson_of(s), s.sim.scenario.get(key)) for _, s in student_sessions(lab)]



def pause_newest(lab: Any, port: int) -> bool:
    """Pause the newest student session of the lab process on ``port`` (a student who
    pressed Pause)."""
    from afe_lab.server.class_board import student_sessions

    sessions = [s for _, s in student_sessions(lab)]
    if lab.port != port or not sessions:
        return False
    max(sessions, key=lambda s: s.id).set_playing(False)
    return True
