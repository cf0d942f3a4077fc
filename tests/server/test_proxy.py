"""Two labs behind Debian's nginx, configured with the very file docs/classroom.md
documents: nginx runs as a normal process with its own configuration in a temporary
folder (not the system service), the labs under the path prefixes /lab1/ and /lab2/ with
``--public-url`` and one keys file; a page load and a websocket go through it, and a
foreign origin does not.  The browser part (viser's client under a path prefix) runs in
Chromium when it is installed."""

from __future__ import annotations

import asyncio
import http.client
import os
import re
import shutil
import socket
import subprocess
import time
from pathlib import Path

import pytest

from afe_lab.server.access import LabKeys
from lab_clients import Viewer, free_port
from waiting import wait_until

pytestmark = pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection")
ROOT = Path(__file__).resolve().parents[2]
NGINX = shutil.which("nginx") or next(
    (p for p in ("/usr/sbin/nginx", "/usr/local/sbin/nginx") if os.access(p, os.X_OK)), None)
if NGINX is None:  # pragma: no cover - scripts/test.sh installs it
    pytest.skip("Debian's nginx is not installed (apt-get install nginx)",
                allow_module_level=True)


def documented_config() -> str:
    """The nginx block of docs/classroom.md."""
    text = (ROOT / "docs" / "classroom.md").read_text()
    blocks = re.findall(r"```nginx\n(.*?)```", text, re.S)
    assert len(blocks) == 1, "docs/classroom.md should hold one nginx block"
    return blocks[0]


@pytest.fixture(scope="module")
def proxied(tmp_path_factory):
    """(nginx port, lab1, lab2, keys): the labs on this machine, nginx in front."""
    from afe_lab.server.lab import start_server

    tmp = tmp_path_factory.mktemp("nginx")
    keys = LabKeys.from_file(tmp / "keys.toml")  # as the lab hosts share it
    port = free_port()
    labs = [start_server(port=0, verbose=False, keys=LabKeys.from_file(tmp / "keys.toml"),
                         public_url=f"http://127.0.0.1:{port}/lab{i}/") for i in (1, 2)]
    config = documented_config()
    for old, new in (("listen 80;", f"listen 127.0.0.1:{port};"),
                     ("server_name labs.example.edu;", "server_name 127.0.0.1;"),
                     ("10.0.0.11:8080", f"127.0.0.1:{labs[0].port}"),
                     ("10.0.0.12:8080", f"127.0.0.1:{labs[1].port}")):
        assert old in config, old
        config = config.replace(old, new)
    temp_paths = "\n".join(f"  {k}_temp_path {tmp}/{k};" for k in
                           ("client_body", "proxy", "fastcgi", "uwsgi", "scgi"))
    user = "user root;\n" if os.geteuid() == 0 else ""
    (tmp / "nginx.conf").write_text(
        f"{user}worker_processes 1;\npid {tmp}/nginx.pid;\nerror_log {tmp}/error.log;\n"
        f"events {{ worker_connections 256; }}\nhttp {{\n  access_log off;\n{temp_paths}\n"
        f"{config}\n}}\n")
    nginx = subprocess.Popen([NGINX, "-p", str(tmp), "-c", str(tmp / "nginx.conf"), "-g",
                              "daemon off;"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        def listening() -> bool:
            with socket.socket() as s:
                return s.connect_ex(("127.0.0.1", port)) == 0

        assert wait_until(listening, 20.0), (nginx.poll(), nginx.stderr and
                                             nginx.stderr.read() if nginx.poll() else "")
        yield port, labs[0], labs[1], keys
    finally:
        nginx.terminate()
        nginx.wait(10)
        for lab in labs:
            lab.stop()


def get(port: int, target: str, **headers: str) -> http.client.HTTPResponse:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    conn.request("GET", target, headers={k.replace("_", "-"): v for k, v in headers.items()})
    response = conn.getresponse()
    response.body = response.read()  # type: ignore[attr-defined]
    conn.close()
    return response


def test_page_loads_and_websockets_go_through_the_proxy(proxied) -> None:
    port, lab1, lab2, keys = proxied
    assert lab1.url == f"http://127.0.0.1:{port}/lab1/?token={keys.student}"
    # the landing page sends each student to one of the labs, the key kept
    landing = get(port, f"/?token={keys.student}")
    assert landing.status == 302
    assert re.fullmatch(rf"http://127\.0\.0\.1:{port}/lab[12]/\?token={keys.student}",
                        landing.headers["Location"]) or re.fullmatch(
        rf"/lab[12]/\?token={keys.student}", landing.headers["Location"])
    # through a proxy the key is needed, even though the labs are bound to loopback
    assert get(port, "/lab1/").status == 403
    for prefix in ("/lab1", "/lab2"):
        page = get(port, f"{prefix}/?token={keys.student}")
        assert page.status == 200 and b'<div id="root">' in page.body
        cookie = page.headers["Set-Cookie"]
        assert f"Path={prefix};" in cookie and "HttpOnly" in cookie

    async def main() -> None:
        jar = {"Cookie": f"{keys.cookie_name}={keys.student}"}
        origin = f"http://127.0.0.1:{port}"
        for lab, prefix in ((lab1, "/lab1"), (lab2, "/lab2")):
            # the websocket a page at .../lab1/ opens: ws://host/lab1, with the cookie
            async with Viewer(f"ws://127.0.0.1:{port}{prefix}", origin=origin,
                              headers=jar) as v:
                assert await v.until(lambda v: "Pause" in v.widgets)
                assert len(lab.sessions) == 1
                (cid,) = lab.sessions
                assert lab.role_of(cid) == "student"
        import websockets

        with pytest.raises(websockets.exceptions.InvalidStatus) as info:
            async with Viewer(f"ws://127.0.0.1:{port}/lab1", origin="http://evil.example",
                              headers=jar):
                pass
        assert info.value.response.status_code == 403

    asyncio.run(main())
    assert wait_until(lambda: not lab1.sessions and not lab2.sessions, 10.0)


@pytest.mark.browser
def test_the_page_works_under_a_path_prefix_in_the_browser(proxied) -> None:
    playwright_api = pytest.importorskip("playwright.sync_api")
    chromium = shutil.which("chromium")
    if chromium is None:  # pragma: no cover
        pytest.skip("Debian's chromium is not installed")
    port, lab1, lab2, keys = proxied
    flags = ["--headless=new", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
             "--enable-unsafe-swiftshader"]
    with playwright_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=flags)
        try:
            page = browser.new_page()
            page.set_default_timeout(90_000)
            sockets: list[str] = []
            page.on("websocket", lambda ws: sockets.append(ws.url))
            page.goto(f"http://127.0.0.1:{port}/?token={keys.student}")
            page.locator("canvas").first.wait_for(timeout=60_000)
            page.get_by_text("Condition (12)", exact=False).first.wait_for(timeout=60_000)
            assert re.match(rf"http://127\.0\.0\.1:{port}/lab[12]/", page.url), page.url
            assert wait_until(lambda: len(lab1.sessions) + len(lab2.sessions) == 1, 30.0)
            assert sockets and all(re.fullmatch(rf"ws://127\.0\.0\.1:{port}/lab[12]", u)
                                   for u in sockets), sockets
            time.sleep(1.0)
            assert "Connecting" not in page.inner_text("body")
            page.close()
        finally:
            browser.close()
