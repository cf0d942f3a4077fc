"""The instructor reveals answers to the class (issue 16: answers "that the instructor
can reveal (class view)") over real websockets: only the instructor's page can, only a
task of the catalog, and every student's Tasks folder shows the answer within seconds."""

from __future__ import annotations

import asyncio
import functools

import pytest

from afe_lab.server.access import LabKeys
from afe_lab.server.class_reveal import ALL_ANSWERS, REVEAL_FILE, checked_reveal
from afe_lab.server.lessons import LessonMenu
from test_instructor import ClassReader

pytestmark = pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection")
KEYS = LabKeys("student-key-reveal-0123456789", "instructor-key-reveal-0123456789")


def test_only_the_catalogs_tasks_can_be_revealed() -> None:
    from afe_lab.errors import ConfigError

    menu = LessonMenu()
    lesson, names = checked_reveal(menu, "paper-sim1", ALL_ANSWERS)
    assert lesson == "paper-sim1" and "printed-sign" in names
    for bad in (("../../etc/passwd", ALL_ANSWERS), ("paper-sim1", "no such task"),
                ("paper-sim1", {"a": 1}), ({"x": 1}, ALL_ANSWERS)):
        with pytest.raises(ConfigError):
            checked_reveal(menu, *bad)


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    from afe_lab.server.instructor import install_instructor_view
    from afe_lab.server.lab import start_server

    folder = tmp_path_factory.mktemp("board")
    server = start_server("paper-sim1", port=0, verbose=False, keys=KEYS,
                          on_start=functools.partial(install_instructor_view, str(folder)))
    yield server, folder
    server.stop()


def test_the_instructor_reveals_an_answer_to_every_student(lab) -> None:
    server, folder = lab
    base = f"ws://127.0.0.1:{server.port}"

    async def main() -> None:
        async with ClassReader(f"{base}/?token={KEYS.student}") as student, \
                ClassReader(f"{base}/instructor?token={KEYS.instructor}") as teacher:
            assert await student.until(lambda v: "Predict and run" in v.widgets, 60.0)
            assert await teacher.until(lambda v: "Reveal to every student" in v.widgets, 30.0)
            await student.pump(1.5)
            assert "Answer" not in student.text()  # nothing given away before
            # a student who sends the instructor's widget a click reveals nothing
            await student.send({"type": "GuiUpdateMessage",
                                "uuid": teacher.widgets["Reveal to every student"],
                                "updates": {"value": True}})
            await student.pump(2.0)
            assert not (folder / REVEAL_FILE).exists()
            assert "Answer" not in student.text()
            # a value that is not one of the lesson's tasks: refused, with the reason
            await teacher.choose("Answer to reveal", "../../etc/passwd")
            await teacher.click("Reveal to every student")
            assert await teacher.until(lambda v: v.told("Reveal refused"), 10.0)
            assert not (folder / REVEAL_FILE).exists()
            # one task's answer
            await teacher.choose("Answer to reveal",
                                 "eq. (10) as printed: dF̂/dt = −Γ_F S_p")
            await teacher.click("Reveal to every student")
            assert await teacher.until(lambda v: v.told("Revealed to the class"), 10.0)
            assert await student.until(lambda v: "revealed by the instructor" in v.text(),
                                       15.0)
            (session,) = server.sessions.values()
            assert session.course["paper-sim1"].revealed == {"printed-sign"}
            assert student.text().count("revealed by the instructor") == 1

    asyncio.run(main())
