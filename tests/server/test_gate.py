"""Who may connect to a running lab, and what a client's messages may do, with real HTTP
requests and websockets speaking viser's protocol: a foreign page gets nothing, the key
opens the page and the websocket (its cookie), uploads are refused at their start, the
lesson and robot menus take only their own names, a full lab says so."""

from __future__ import annotations

import asyncio
import http.client
import time

import pytest

from afe_lab.server.access import LabKeys
from lab_clients import Viewer
from waiting import wait_until

pytestmark = pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection")

KEYS = LabKeys("student-key-0123456789", "instructor-key-0123456789")


@pytest.fixture(scope="module")
def lab():
    from afe_lab.server.lab import start_server

    server = start_server(port=0, verbose=False, keys=KEYS, require_key=True)
    yield server
    server.stop()


def get(lab, target: str, host: str | None = None, **headers: str) -> http.client.HTTPResponse:
    conn = http.client.HTTPConnection("127.0.0.1", lab.port, timeout=10)
    conn.putrequest("GET", target, skip_host=True, skip_accept_encoding=True)
    conn.putheader("Host", host or f"127.0.0.1:{lab.port}")
    for k, v in headers.items():
        conn.putheader(k.replace("_", "-"), v)
    conn.endheaders()
    response = conn.getresponse()
    response.body = response.read()  # type: ignore[attr-defined]
    conn.close()
    return response


def ws_url(lab) -> str:
    return f"ws://127.0.0.1:{lab.port}"


def own_origin(lab) -> str:
    return f"http://127.0.0.1:{lab.port}"


def cookie(key: str) -> dict[str, str]:
    return {"Cookie": f"{KEYS.cookie_name}={key}"}


async def refused_status(url: str, **kw) -> int | None:
    import websockets

    try:
        async with Viewer(url, **kw):
            return None
    except websockets.exceptions.InvalidStatus as exc:
        return exc.response.status_code


def test_the_key_opens_the_page_and_its_cookie_the_websocket(lab) -> None:
    assert lab.url == f"http://127.0.0.1:{lab.port}/?token={KEYS.student}"
    assert lab.instructor_url.endswith(f"?token={KEYS.instructor}")
    no_key = get(lab, "/")
    assert no_key.status == 403 and b"link" in no_key.body and b"<html" not in \
        no_key.body.lower().replace(b"<!doctype html><html", b"")
    page = get(lab, f"/?token={KEYS.student}")
    assert page.status == 200 and b"<div id=\"root\">" in page.body  # viser's client
    set_cookie = page.headers["Set-Cookie"]
    assert set_cookie.startswith(f"{KEYS.cookie_name}={KEYS.student};")
    assert "HttpOnly" in set_cookie and "SameSite=Strict" in set_cookie
    assert get(lab, "/?token=not-the-key-0123456789").status == 403

    async def main() -> None:
        assert await refused_status(ws_url(lab), origin=own_origin(lab)) == 403
        assert await refused_status(ws_url(lab), origin=own_origin(lab),
                                    headers=cookie("wrong-key-0123456789xx")) == 403
        for key, role in ((KEYS.student, "student"), (KEYS.instructor, "instructor")):
            async with Viewer(ws_url(lab), origin=own_origin(lab), headers=cookie(key)) as v:
                assert await v.until(lambda v: "Pause" in v.widgets)
                roles = {lab.role_of(cid) for cid in lab.sessions}
                assert roles == {role}, roles
        # a headless client may carry the key in the websocket's own URL
        async with Viewer(f"{ws_url(lab)}/?token={KEYS.student}") as v:
            assert await v.until(lambda v: "Pause" in v.widgets)

    asyncio.run(main())


def test_a_foreign_page_gets_nothing(lab) -> None:
    evil = get(lab, f"/?token={KEYS.student}", Origin="http://evil.example")
    assert evil.status == 403 and "Set-Cookie" not in evil.headers
    rebinding = get(lab, f"/?token={KEYS.student}", host=f"evil.example:{lab.port}")
    assert rebinding.status == 403 and b"evil.example" in rebinding.body
    no_cors = get(lab, f"/?token={KEYS.student}", Sec_Fetch_Site="cross-site",
                  Sec_Fetch_Mode="no-cors")
    assert no_cors.status == 403
    link = get(lab, f"/?token={KEYS.student}", Sec_Fetch_Site="cross-site",
               Sec_Fetch_Mode="navigate")
    assert link.status == 200  # a link from another site (the course page) opens the lab
    before = lab.sessions_opened

    async def main() -> None:
        # a foreign page's websocket: even holding the cookie (the browser sends it), no
        assert await refused_status(ws_url(lab), origin="http://evil.example",
                                    headers=cookie(KEYS.student)) == 403
        assert await refused_status(ws_url(lab), origin=f"http://localhost:{lab.port + 1}",
                                    headers=cookie(KEYS.student)) == 403

    asyncio.run(main())
    assert lab.sessions_opened == before


def test_uploads_are_refused_at_their_start_and_bad_files_in_one_line(lab, capfd) -> None:
    from afe_lab.server.export import MAX_UPLOAD_BYTES

    good = _downloaded_setup(lab)

    async def upload(v: Viewer, data: bytes, name: str = "setup.toml",
                     declared: int | None = None, parts: list[bytes] | None = None) -> None:
        uid = v.widgets["Upload setup (TOML)"]
        size = len(data) if declared is None else declared
        chunks = parts if parts is not None else [data[i:i + 512 * 1024]
                                                   for i in range(0, len(data), 512 * 1024)]
        transfer = f"t-{time.monotonic_ns()}"
        await v.send({"type": "FileTransferStartUpload", "source_component_uuid": uid,
                      "transfer_uuid": transfer, "filename": name, "mime_type": "text/plain",
                      "size_bytes": size, "part_count": len(chunks)})
        for i, chunk in enumerate(chunks):
            await v.send({"type": "FileTransferPart", "source_component_uuid": uid,
                          "transfer_uuid": transfer, "part_index": i, "content": chunk})

    def held(cid: int) -> int:
        gui = lab.viser.get_clients()[cid].gui
        return sum(len(p) for st in gui._current_file_upload_states.values()
                   for p in st["parts"].values())

    async def main() -> None:
        async with Viewer(ws_url(lab), origin=own_origin(lab), headers=cookie(KEYS.student)) \
                as v:
            assert await v.until(lambda v: "Upload setup (TOML)" in v.widgets)
            (cid,) = lab.sessions
            session = lab.sessions[cid]
            # declared 100 MB: refused before a byte is kept, whatever the browser sends
            await v.send({"type": "FileTransferStartUpload",
                          "source_component_uuid": v.widgets["Upload setup (TOML)"],
                          "transfer_uuid": "huge", "filename": "huge.toml",
                          "mime_type": "text/plain", "size_bytes": 100 * 2**20,
                          "part_count": 200})
            for i in range(3):
                await v.send({"type": "FileTransferPart", "transfer_uuid": "huge",
                              "source_component_uuid": v.widgets["Upload setup (TOML)"],
                              "part_index": i, "content": b"x" * 512 * 1024})
            assert await v.until(lambda v: v.told("Upload refused", "too large"))
            assert held(cid) == 0
            # parts beyond the declared size: the transfer is dropped
            await upload(v, b"x" * 10, declared=10, parts=[b"x" * 10, b"y" * 4000])
            assert await v.until(lambda v: v.told("more than the file's size"))
            assert held(cid) == 0
            v.notifications.clear()
            cases = {
                "deep.toml": (b"a = " + b"[" * 5000 + b"]" * 5000, "nested too deeply"),
                "robot.toml": (good.replace(b'robot = "scara"', b'robot = "/etc/robot.toml"'),
                               "must be one of the lab's robots"),
                "dt.toml": (good.replace(b"dt = 0.001", b"dt = 1e-06"), "sim.dt"),
                "extends.toml": (b'extends = "paper-sim1"\n', "without 'extends'"),
                "nan.toml": (good.replace(b"K_F = 0.004", b"K_F = nan"), "gains.K_F"),
                "seed.toml": (good.replace(b"seed = 0", b"seed = -1"),
                              "disturbances.noise.seed"),
                "amplitude.toml": (good.replace(b"amplitude = 5.0", b"amplitude = 1e308", 1),
                                   "amplitude: must be"),
                "expr.toml": (good + b'[[checks]]\nname = "x"\nexpr = "'
                              + b"+".join([b"f_x"] * 20000) + b'"\nmax = 1.0\n',
                              "checks"),
                "unknown.toml": (b"nonsense = 1\n" + good, "unknown key"),
                "binary.toml": (b"\xff\xfe\x00", "not a UTF-8 text file"),
            }
            for name, (data, words) in cases.items():
                assert len(data) <= MAX_UPLOAD_BYTES
                await upload(v, data, name)
                assert await v.until(lambda v, n=name, w=words: v.told(n, w)), \
                    (name, v.notifications)
            for _title, body in v.notifications:
                assert "\n" not in body and "/work" not in body and "lessons/" not in body
            assert session.sim.scenario.get("gains.K_F") == 0.004
            await upload(v, good.replace(b"K_F = 0.004", b"K_F = 0.006"), "mine.toml")
            assert await v.until(lambda v: session.sim.scenario.get("gains.K_F") == 0.006)

    asyncio.run(main())
    err = capfd.readouterr()
    assert "Traceback" not in err.err + err.out


def _downloaded_setup(lab) -> bytes:
    from afe_lab.server.session import LabSession

    text = LabSession("paper-sim1").scenario_toml().encode()
    for needle in (b"dt = 0.001", b"K_F = 0.004", b'robot = "scara"', b"seed = 0",
                   b"amplitude = 5.0"):
        assert needle in text, needle
    return text


def test_the_menus_take_only_their_own_names(lab, monkeypatch) -> None:
    import afe_lab.config.scenario as scenario_module

    read: list[str] = []
    real = scenario_module._read_toml
    monkeypatch.setattr(scenario_module, "_read_toml",
                        lambda path: read.append(str(path)) or real(path))

    async def main() -> None:
        async with Viewer(ws_url(lab), origin=own_origin(lab), headers=cookie(KEYS.student)) \
                as v:
            # the GUI arrives widget by widget: wait for both menus, not the first
            assert await v.until(lambda v: {"Lesson (restarts)", "Robot (resets)"}
                                 <= v.widgets.keys())
            (session,) = lab.sessions.values()
            menu, robot = v.widgets["Lesson (restarts)"], v.widgets["Robot (resets)"]
            read.clear()
            for value in ("/proc/self/environ", "../../../etc/passwd",
                          "lessons/02-paper-sim2-friction/lesson.toml", "/no/such.toml",
                          "paper-sim1.toml"):
                await v.send({"type": "GuiUpdateMessage", "uuid": menu,
                              "updates": {"value": value}})
                assert await v.until(lambda v, x=value: v.told("no lesson", x[:20])), value
            await v.send({"type": "GuiUpdateMessage", "uuid": robot,
                          "updates": {"value": "../robots/scara/robot.toml"}})
            assert await v.until(lambda v: v.told("Robot", "is not one of"))
            assert read == [], "a client's value made the server read a file"
            for _, body in v.notifications:
                assert "/work" not in body and "site-packages" not in body
            assert session.sim.scenario.name == "paper-sim1"
            await v.send({"type": "GuiUpdateMessage", "uuid": menu,
                          "updates": {"value": "paper-sim2-friction"}})
            assert await v.until(lambda v: session.sim.scenario.name == "paper-sim2-friction")

    asyncio.run(main())


def test_a_client_sets_only_values(lab) -> None:
    """viser applies any prop a client names; the guard lets a client set ``value`` only
    (a crafted ``update_cb`` would break the widget's callbacks)."""
    async def main() -> None:
        async with Viewer(ws_url(lab), origin=own_origin(lab), headers=cookie(KEYS.student)) \
                as v:
            assert await v.until(lambda v: "Pause" in v.widgets)
            (session,) = lab.sessions.values()
            pause = v.widgets["Pause"]
            await v.send({"type": "GuiUpdateMessage", "uuid": pause,
                          "updates": {"update_cb": [], "value": True}})
            await v.send({"type": "GuiUpdateMessage", "uuid": pause,
                          "updates": {"disabled": True}})
            await v.pump(0.5)
            assert session.playing
            await v.send({"type": "GuiUpdateMessage", "uuid": pause,
                          "updates": {"value": True}})
            assert await v.until(lambda v: not session.playing, 10.0)

    asyncio.run(main())


def test_a_full_lab_says_so() -> None:
    from afe_lab.server.lab import start_server
    from afe_lab.server.limits import LabLimits

    small = start_server(port=0, verbose=False, keys=KEYS, limits=LabLimits(max_students=1))
    try:
        async def main() -> None:
            async with Viewer(ws_url(small)) as first:
                assert await first.until(lambda v: "Pause" in v.widgets)
                page = get(small, "/")
                assert page.status == 503 and b"The lab is full" in page.body
                async with Viewer(ws_url(small)) as second:
                    assert await second.until(lambda v: v.told("The lab is full"))
                    assert "Pause" not in second.widgets and len(small.sessions) == 1
                # the instructor is let in all the same
                async with Viewer(ws_url(small), headers=cookie(KEYS.instructor)) as teacher:
                    assert await teacher.until(lambda v: "Pause" in v.widgets)
            assert await asyncio.to_thread(wait_until, lambda: not small.sessions, 10.0)
            assert get(small, "/").status == 200
            async with Viewer(ws_url(small)) as third:
                assert await third.until(lambda v: "Pause" in v.widgets)

        asyncio.run(main())
    finally:
        small.stop()


def test_another_page_gets_its_own_connections_with_their_role() -> None:
    """The hook of the instructor's view: ``add_page`` serves viser's client at another
    path; a connection from that page goes to its callback, with the role its key gave,
    instead of getting a student's session."""
    from afe_lab.server.lab import start_server

    seen: list[tuple[str | None, str]] = []
    left: list[int] = []

    def pages(lab) -> None:
        lab.add_page("/instructor", lambda client, d: seen.append((d.role, d.page)),
                     lambda client: left.append(client.client_id))

    lab = start_server(port=0, verbose=False, keys=KEYS, require_key=True, on_start=pages)
    try:
        assert get(lab, f"/instructor?token={KEYS.instructor}").status == 200
        assert get(lab, "/instructor").status == 403

        async def main() -> None:
            for key in (KEYS.instructor, KEYS.student):
                async with Viewer(f"{ws_url(lab)}/instructor", origin=own_origin(lab),
                                  headers=cookie(key)) as v:
                    await v.pump(1.0)
                    assert "Pause" not in v.widgets and not lab.sessions

        asyncio.run(main())
        assert wait_until(lambda: len(left) == 2, 10.0)
        assert seen == [("instructor", "/instructor"), ("student", "/instructor")]
    finally:
        lab.stop()
