"""``--shared``: one simulation for every browser, driven by the presenter (a connection
holding the instructor's key); the students watch, and the server refuses what they send."""

from __future__ import annotations

import asyncio

import pytest

from afe_lab.server.access import LabKeys
from lab_clients import Viewer

pytestmark = pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection")
KEYS = LabKeys("student-key-0123456789", "instructor-key-0123456789")


def test_only_the_presenter_drives_a_shared_lab() -> None:
    from afe_lab.server.lab import start_server

    lab = start_server(port=0, shared=True, verbose=False, keys=KEYS)
    url = f"ws://127.0.0.1:{lab.port}"
    cookie = {"Cookie": f"{KEYS.cookie_name}={KEYS.instructor}"}
    session = lab.shared_session
    try:
        async def main() -> None:
            async with Viewer(url) as student, Viewer(url, headers=cookie) as presenter:
                assert await presenter.until(lambda v: "Pause" in v.widgets
                                             and "Upload setup (TOML)" in v.widgets)
                assert await student.until(lambda v: "Download run (CSV)" in v.widgets)
                await student.pump(1.0)
                # the students see the lesson and the downloads, none of the controls
                for label in ("Pause", "Reset", "Upload setup (TOML)", "Lesson (restarts)",
                              "Speed [× real time]"):
                    assert label not in student.widgets, label
                k_f = session.sim.scenario.get("gains.K_F")
                # a student who sends every widget of the class a value (the
                # presenter's uuids included) changes nothing
                for uid, msg in {**presenter.messages, **student.messages}.items():
                    value = msg.get("value")
                    if isinstance(value, bool) or value is None:
                        value = True
                    elif isinstance(value, int | float):
                        value = value * 2 + 1
                    await student.send({"type": "GuiUpdateMessage", "uuid": uid,
                                        "updates": {"value": value}})
                await student.send({"type": "FileTransferStartUpload",
                                    "source_component_uuid":
                                        presenter.widgets["Upload setup (TOML)"],
                                    "transfer_uuid": "x", "filename": "x.toml",
                                    "mime_type": "text/plain", "size_bytes": 10,
                                    "part_count": 1})
                await student.pump(1.5)
                assert session.playing and session.sim.scenario.get("gains.K_F") == k_f
                assert session.speed == 1.0
                # the presenter's own controls drive the one simulation
                await presenter.send({"type": "GuiUpdateMessage",
                                      "uuid": presenter.widgets["Pause"],
                                      "updates": {"value": True}})
                assert await presenter.until(lambda v: not session.playing, 10.0)

        asyncio.run(main())
    finally:
        lab.stop()
