"""The course's recommended path in the lab's lesson picker: the menu in the path's
order and a line saying where the open lesson sits — the pure functions, and the panel a
headless websocket client receives."""

from __future__ import annotations

import asyncio

import msgspec
import pytest

from afe_lab.course.path import course_path
from afe_lab.server.course_note import course_note, course_order
from lab_clients import Viewer


def test_the_menu_follows_the_path_then_the_rest() -> None:
    path = course_path()
    names = ["errata", "paper-sim1", "not-on-the-path", "virtual-spring"]
    ordered = course_order(names, path)
    on_path = [n for n in path.lessons if n in names]
    assert ordered[:len(on_path)] == on_path
    assert ordered[-1] == "not-on-the-path" and sorted(ordered) == sorted(names)


def test_the_note_names_the_part_the_step_and_the_next_lesson() -> None:
    path = course_path()
    lab = next(p for p in path.parts if p.name == "lab")
    first, second = lab.lessons[:2]
    note = course_note(first, path)
    assert note is not None and lab.title in note
    assert f"lesson 1 of {len(lab.lessons)}" in note and f"`{second}`" in note
    last = path.lessons[-1]
    assert "Next on the path" not in (course_note(last, path) or "")
    assert course_note("not-on-the-path", path) is None


@pytest.fixture(scope="module")
def lab():
    from afe_lab.server.lab import start_server

    server = start_server("paper-sim1", port=0, verbose=False)
    yield server
    server.stop()


class PanelReader(Viewer):
    """A Viewer that also keeps the content of every Markdown widget (as made, and as
    updated since: viser may send a widget's content in an update of its own)."""

    def __init__(self, url: str) -> None:
        super().__init__(url)
        self._markdown: dict[str, str] = {}

    @property
    def markdown(self) -> list[str]:
        return list(self._markdown.values())

    def _take(self, frame: bytes) -> None:
        super()._take(frame)
        from afe_lab.server.bench import _payload

        for m in msgspec.msgpack.decode(_payload(frame, self._zstd))["messages"]:
            props = m.get("props") or {}
            if m.get("type") == "GuiMarkdownMessage":
                self._markdown[m["uuid"]] = str(props.get("_markdown",
                                                          props.get("content", "")))
            elif m.get("type") == "GuiUpdateMessage" and m.get("uuid") in self._markdown:
                updates = m.get("updates") or {}
                for key in ("_markdown", "content"):
                    if key in updates:
                        self._markdown[m["uuid"]] = str(updates[key])


def test_the_lab_panel_shows_the_path(lab) -> None:
    path = course_path()

    async def main() -> None:
        async with PanelReader(lab.url.replace("http", "ws", 1)) as v:
            assert await v.until(lambda v: "Lesson (restarts)" in v.widgets
                                 and any("Next on the path" in t for t in v.markdown), 60.0)
            menu = v.messages[v.widgets["Lesson (restarts)"]]
            options = list(menu["props"]["options"])
            assert options[:len(path.lessons)] == path.lessons
            assert menu.get("value", menu["props"].get("value")) == "paper-sim1"
            note = next(t for t in v.markdown if "Next on the path" in t)
            assert "lesson 1 of" in note and path.lessons[path.lessons.index("paper-sim1") + 1] \
                in note

    asyncio.run(main())


def test_the_path_is_read_once_however_many_ask_at_once(monkeypatch) -> None:
    """A class opening the lab together asks for the course's path from as many threads
    (viser builds each student's lab in its own): one reads it, the others wait for it."""
    import threading
    import time

    from afe_lab.server import course_note

    calls: list[int] = []

    def slow_read():
        calls.append(1)
        time.sleep(0.2)
        return course_path()

    monkeypatch.setattr(course_note, "course_path", slow_read)
    course_note._read_shipped_path.cache_clear()
    got: list[object] = []
    try:
        threads = [threading.Thread(target=lambda: got.append(course_note.shipped_path()))
                   for _ in range(12)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(30.0)
    finally:
        monkeypatch.undo()
        course_note._read_shipped_path.cache_clear()
        course_note.shipped_path()  # read again, as the lab had it
    assert len(calls) == 1 and len(got) == 12
    assert got[0] is not None and all(g is got[0] for g in got)


def test_students_opening_the_lab_together_read_no_lesson_file(lab, monkeypatch) -> None:
    """The lab reads its lesson and the course's path when it starts: four students
    connecting at once each get the lesson's panel (its text folder and the path's
    line) without a lesson file being read; four more find every text rendered."""
    from afe_lab.course import catalog, markdown
    from afe_lab.server import course_note

    read: list[str] = []
    rendered: list[str] = []
    real_read, real_render = catalog._read_lesson, markdown._render
    monkeypatch.setattr(catalog, "_read_lesson",
                        lambda *a: read.append(str(a[0])) or real_read(*a))
    monkeypatch.setattr(course_note, "course_path",
                        lambda *a: read.append("course.toml") or course_path(*a))

    async def one() -> bool:
        async with PanelReader(lab.url.replace("http", "ws", 1)) as v:
            # and the lab is live (its plots made, the arm moving): the tab does not
            # close while its lab is still being built
            return await v.until(lambda v: any(k.startswith("Lesson: ") for k in v.widgets)
                                 and any("Next on the path" in t for t in v.markdown)
                                 and "RunJavascriptMessage" in v.types  # the charts
                                 and v.types.get("SetOrientationMessage", 0) > 2, 90.0)

    async def class_of_four() -> list[bool]:
        return list(await asyncio.gather(*(one() for _ in range(4))))

    assert asyncio.run(class_of_four()) == [True] * 4
    assert read == []
    monkeypatch.setattr(markdown, "_render", lambda t: rendered.append(t) or real_render(t))
    assert asyncio.run(class_of_four()) == [True] * 4
    assert read == [] and rendered == []
