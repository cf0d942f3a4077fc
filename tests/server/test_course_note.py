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
    """A Viewer that also keeps the content of every Markdown widget."""

    def __init__(self, url: str) -> None:
        super().__init__(url)
        self.markdown: list[str] = []

    def _take(self, frame: bytes) -> None:
        super()._take(frame)
        from afe_lab.server.bench import _payload

        for m in msgspec.msgpack.decode(_payload(frame, self._zstd))["messages"]:
            props = m.get("props") or {}
            if m.get("type") == "GuiMarkdownMessage":
                self.markdown.append(str(props.get("_markdown", props.get("content", ""))))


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
