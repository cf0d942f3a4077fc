"""The instructor's page (issue 13, item 8) over real websockets, with the class spread
over two lab processes: it heads "N students" with a row per student of both processes,
pushes a lesson or a task preset to everyone (names of the catalog only; a student who
arrives later starts where the push put the class), downloads the
class's results as CSV, and shows nothing of the class without the instructor's key."""

from __future__ import annotations

import asyncio
import csv
import functools
import io
import os
import re
from pathlib import Path

import pytest

from afe_lab.server.access import LabKeys
from lab_clients import Viewer, free_port

pytestmark = pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection")
KEYS = LabKeys("student-key-0123456789", "instructor-key-0123456789")
HERE = Path(__file__).resolve().parent


class ClassReader(Viewer):
    """A viewer that keeps every HTML/Markdown content it was sent (and its updates) and
    the files it was sent."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.contents: dict[str, str] = {}
        self.files: dict[str, dict] = {}
        self.updated: dict[tuple[str, str], int] = {}  # (uuid, prop) -> updates sent

    def _take(self, frame: bytes) -> None:
        import msgspec

        from afe_lab.server.bench import _payload

        for m in msgspec.msgpack.decode(_payload(frame, self._zstd))["messages"]:
            kind = m.get("type", "")
            props = m.get("props") or {}
            if kind == "GuiHtmlMessage":
                self.contents[m["uuid"]] = props.get("content", "")
            elif kind == "GuiMarkdownMessage":
                self.contents[m["uuid"]] = props.get("_markdown", "")
            elif kind == "GuiUpdateMessage" and "content" in (m.get("updates") or {}):
                self.contents[m["uuid"]] = m["updates"]["content"]
            if kind == "GuiUpdateMessage":
                for prop in m.get("updates") or {}:
                    key = (m["uuid"], prop)
                    self.updated[key] = self.updated.get(key, 0) + 1
            elif kind == "FileTransferStartDownload":
                self.files[m["transfer_uuid"]] = {"name": m["filename"], "parts": {},
                                                  "count": m["part_count"]}
            elif kind == "FileTransferPart" and m["transfer_uuid"] in self.files:
                self.files[m["transfer_uuid"]]["parts"][m["part_index"]] = m["content"]
        super()._take(frame)

    def text(self) -> str:
        return "\n".join(self.contents.values())

    def downloaded(self) -> list[tuple[str, bytes]]:
        return [(f["name"], b"".join(f["parts"][i] for i in range(f["count"])))
                for f in self.files.values() if len(f["parts"]) == f["count"]]

    async def widget(self, label: str, timeout: float = 20.0) -> str:
        """The uuid of the widget ``label``, once it has arrived (a page reaches the client
        one widget at a time: a text seen is no sign that a later widget is there)."""
        assert await self.until(lambda v: label in v.widgets, timeout), \
            f"no widget {label!r} within {timeout} s: {sorted(self.widgets)}"
        return self.widgets[label]

    async def click(self, label: str) -> None:
        await self.send({"type": "GuiUpdateMessage", "uuid": await self.widget(label),
                         "updates": {"value": True}})

    async def choose(self, label: str, value: object) -> None:
        await self.send({"type": "GuiUpdateMessage", "uuid": await self.widget(label),
                         "updates": {"value": value}})

    async def choose_lesson(self, lesson: object) -> None:
        """Choose ``lesson`` and wait until its callback has reset the preset menu: viser
        runs callbacks in a pool, so a preset chosen at once may be reset after it (and
        the push then goes without it). The callback sets the answer menu's options
        last, after the preset's value, so their arrival says the preset is reset."""
        key = (await self.widget("Answer to reveal"), "options")
        before = self.updated.get(key, 0)
        await self.choose("Lesson", lesson)
        assert await self.until(lambda v: v.updated.get(key, 0) > before, 10.0), \
            f"the lesson's menus were not updated after choosing {lesson!r}"


@pytest.fixture(scope="module")
def classroom(tmp_path_factory):
    from afe_lab.server.instructor import install_instructor_view
    from afe_lab.server.multi import MultiLab

    folder = tmp_path_factory.mktemp("board")
    old = os.environ.get("PYTHONPATH", "")
    os.environ["PYTHONPATH"] = os.pathsep.join([old, str(HERE)])  # lab_probes
    try:
        multi = MultiLab(port=free_port(), processes=2, keys=KEYS,
                         on_start=functools.partial(install_instructor_view, str(folder)))
        multi.start()
    finally:
        os.environ["PYTHONPATH"] = old
    yield multi, folder
    multi.stop()


def settings(multi, key: str) -> list[tuple[str, object]]:
    from lab_probes import student_settings

    return [row for rows in multi.call(student_settings, key) for row in rows]


def test_the_instructor_sees_the_whole_class_and_pushes_to_it(classroom) -> None:
    multi, folder = classroom
    p0, p1 = multi.ports
    instructor_url = f"ws://127.0.0.1:{p1}/instructor?token={KEYS.instructor}"

    async def main() -> None:
        async with ClassReader(f"ws://127.0.0.1:{p0}") as a, \
                ClassReader(f"ws://127.0.0.1:{p0}") as b, \
                ClassReader(f"ws://127.0.0.1:{p1}") as c, \
                ClassReader(instructor_url) as teacher, \
                ClassReader(f"ws://127.0.0.1:{p0}/instructor") as nosy:
            students = (a, b, c)
            for s in students:
                assert await s.until(lambda v: "Download run (CSV)" in v.widgets, 30.0)
            # three students over two processes, one row each, on the instructor's page
            # (served by the second process)
            assert await teacher.until(lambda v: "3 students" in v.text(), 20.0), \
                teacher.text()
            table = teacher.text()
            assert f"title='port {p0}'>lab 1<" in table and f"title='port {p1}'>lab 2<" in table
            assert table.count("paper-sim1") == 3
            assert re.search(r">(running|paused)<", table)
            # a page without the instructor's key: a note, nothing of the class
            await nosy.pump(2.5)
            assert "instructor's link" in nosy.text()
            assert not re.search(r"\d+ students?\b", nosy.text())
            assert "title='port" not in nosy.text() and "paper-sim1" not in nosy.text()
            assert "Push to every student" not in nosy.widgets
            # ... and a student who sends the instructor's widgets values pushes nothing
            for label in ("Lesson", "Push to every student"):
                await a.send({"type": "GuiUpdateMessage", "uuid": await teacher.widget(label),
                              "updates": {"value": "virtual-spring" if label == "Lesson"
                                          else True}})
            await a.pump(2.0)
            assert not (folder / "push.json").exists()
            assert {lesson for lesson, _ in settings(multi, "sim.dt")} == {"paper-sim1"}
            # values that are not the catalog's are refused, with the reason
            for lesson, preset in (("../../etc/passwd", None), ("/proc/self/environ", None),
                                   ("paper-sim1", "gains.K_F = 1e9"),
                                   ({"a": 1}, None)):
                teacher.notifications.clear()
                if preset is not None:
                    await teacher.choose_lesson(lesson)
                    await teacher.choose("Task preset", preset)
                else:
                    await teacher.choose("Lesson", lesson)
                await teacher.click("Push to every student")
                assert await teacher.until(lambda v: v.told("Push refused"), 10.0), lesson
            assert not (folder / "push.json").exists()
            # a task preset of the catalog, for everyone in both processes
            await teacher.choose_lesson("paper-sim1")
            await teacher.choose("Task preset",
                                 "Γ_Ξ = 0: no compliance estimate. Predict the force error")
            await teacher.click("Push to every student")
            assert await teacher.until(lambda v: v.told("Pushed to the class"), 10.0)

            def preset_everywhere() -> bool:
                return settings(multi, "gains.Gamma_Xi") == [("paper-sim1", 0.0)] * 3

            assert await wait_async(preset_everywhere, 15.0), settings(multi, "gains.Gamma_Xi")
            for s in students:
                assert await s.until(lambda v: v.told("From the instructor", "Γ_Ξ = 0"), 10.0)
            # a lesson for everyone; its run (1.5 s) ends and the table shows its checks
            await teacher.choose("Lesson", "virtual-spring")
            await teacher.choose("Task preset", "(the lesson's own settings)")
            await teacher.click("Push to every student")
            assert await wait_async(lambda: {x for x, _ in settings(multi, "sim.dt")} ==
                                    {"virtual-spring"}, 15.0)
            assert await teacher.until(lambda v: v.text().count("4/4") == 3, 30.0), \
                teacher.text()
            assert "force settles" in teacher.text()
            # three identical runs (a pushed lesson nobody touched): one result, shared
            # by both processes through the board folder
            assert len(list(folder.glob("checks-*.json"))) == 1
            # the class's results as CSV
            await teacher.click("Download the class's results (CSV)")
            assert await teacher.until(lambda v: bool(v.downloaded()), 10.0)
            name, data = teacher.downloaded()[0]
            assert name.endswith(".csv")
            rows = list(csv.DictReader(io.StringIO(data.decode())))
            assert len(rows) == 3
            assert {r["lesson"] for r in rows} == {"virtual-spring"}
            assert {r["lab_port"] for r in rows} == {str(p0), str(p1)}
            assert all(r["checks_passed"] == r["checks_total"] == "4" for r in rows)
            assert all(r["check: force settles"] == "pass" for r in rows)
            # a student who arrives after the push starts on the pushed lesson, and is told
            async with ClassReader(f"ws://127.0.0.1:{p1}") as late:
                assert await late.until(lambda v: "Download run (CSV)" in v.widgets, 30.0)
                assert await late.until(
                    lambda v: v.told("From the instructor", "virtual-spring"), 10.0)
                assert await wait_async(lambda: [x for x, _ in settings(multi, "sim.dt")]
                                        == ["virtual-spring"] * 4, 15.0), \
                    settings(multi, "sim.dt")
                assert await teacher.until(lambda v: "4 students" in v.text(), 15.0)
            assert await teacher.until(lambda v: "3 students" in v.text(), 15.0)
            # a student who closes the tab is gone from the table
            await c.ws.close()
            assert await teacher.until(lambda v: "2 students" in v.text(), 15.0)

    asyncio.run(main())


async def wait_async(predicate, timeout: float) -> bool:
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout
    while loop.time() < end:
        if await asyncio.to_thread(predicate):
            return True
        await asyncio.sleep(0.3)
    return bool(await asyncio.to_thread(predicate))


def test_the_instructor_page_of_a_shared_lab(tmp_path) -> None:
    """``--shared``: the students watch one simulation; the page lists them and a push
    switches the one simulation."""
    from afe_lab.server.instructor import install_instructor_view
    from afe_lab.server.lab import start_server

    lab = start_server(port=0, shared=True, verbose=False, keys=KEYS,
                       on_start=functools.partial(install_instructor_view, str(tmp_path)))
    url = f"ws://127.0.0.1:{lab.port}"
    try:
        async def main() -> None:
            async with ClassReader(url) as a, ClassReader(url) as b, \
                    ClassReader(f"{url}/instructor?token={KEYS.instructor}") as teacher:
                for s in (a, b):
                    assert await s.until(lambda v: "Download run (CSV)" in v.widgets, 30.0)
                assert await teacher.until(lambda v: "2 students" in v.text(), 20.0), \
                    teacher.text()
                await teacher.choose("Lesson", "virtual-spring")
                await teacher.click("Push to every student")
                assert await wait_async(
                    lambda: lab.lesson_of(lab.shared_session) == "virtual-spring", 15.0)
                assert await teacher.until(lambda v: v.text().count("virtual-spring") >= 2,
                                           15.0)

        asyncio.run(main())
    finally:
        lab.stop()
