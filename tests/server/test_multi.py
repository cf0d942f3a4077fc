"""``afe-lab serve`` with several lab processes behind one URL (:mod:`afe_lab.server.multi`
and its front, :mod:`afe_lab.server.front`): the redirect, its safety, the front's
timeouts, a killed and a hung lab process, a full class, and the command's checks."""

from __future__ import annotations

import asyncio
import http.client
import os
import re
import signal
import socket
import time

import pytest

from lab_clients import Viewer, client_thread
from waiting import wait_until

pytestmark = pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection")


def raw(port: int, head: bytes, timeout: float = 10.0) -> bytes:
    """Send ``head`` as is and read the whole answer."""
    with socket.create_connection(("127.0.0.1", port), timeout) as s:
        s.sendall(head)
        out = b""
        while chunk := s.recv(65536):
            out += chunk
    return out


def location(port: int, target: str = "/", host: str = "127.0.0.1") -> tuple[int, str]:
    answer = raw(port, f"GET {target} HTTP/1.1\r\nHost: {host}\r\n\r\n".encode())
    status = int(answer.split(b" ", 2)[1])
    found = re.search(rb"\r\nLocation: ([^\r]*)", answer)
    return status, found.group(1).decode() if found else ""


@pytest.fixture(scope="module")
def multi():
    from afe_lab.server.multi import MultiLab

    lab = MultiLab(port=0, processes=2).start()
    yield lab
    procs = [w.process for w in lab.workers]
    lab.stop()
    assert not any(p.is_alive() for p in procs)


def test_several_lab_processes_share_one_url(multi) -> None:
    import urllib.request

    assert len(set(multi.ports)) == 2 and multi.port not in multi.ports
    assert multi.fast_paths is not None  # a lab process's, logged by afe-lab serve
    status, where = location(multi.port, "/?lesson=x")
    assert status == 302
    assert re.fullmatch(r"http://127\.0\.0\.1:(\d+)/\?lesson=x", where), where
    assert int(where.split(":")[2].split("/")[0]) in multi.ports
    # a page load follows the redirect to a lab that serves viser's client
    with urllib.request.urlopen(multi.url) as page:
        assert page.status == 200 and b"<html" in page.read().lower()
    outs: list[dict] = [{}, {}]
    threads = [client_thread(multi.url, 8.0, o) for o in outs]
    assert wait_until(lambda: sorted(multi.client_counts()) == [1, 1], 30.0), \
        multi.client_counts()  # one student in each process
    for th in threads:
        th.join(15.0)
    assert all(o.get("plot_updates", 0) > 0 for o in outs), outs
    assert wait_until(lambda: multi.client_counts() == [0, 0], 15.0)


@pytest.mark.parametrize(("target", "host"), [
    ("/", "evil.example"), ("/", "evil.example:8080"), ("/a/b?c=d", "[::1]:1"),
])
def test_the_redirect_ignores_the_host_header(multi, target: str, host: str) -> None:
    status, where = location(multi.port, target, host)
    assert status == 302 and where.startswith("http://127.0.0.1:") and "evil" not in where
    assert where.endswith(target)


@pytest.mark.parametrize("target", ["@evil.example/", "//evil.example/", "http://evil.example/",
                                    "/\\evil", "/a b"])
def test_a_target_that_is_not_a_path_is_refused(multi, target: str) -> None:
    status, where = location(multi.port, target)
    assert status == 400 and where == ""


def test_slow_requests_time_out_and_hold_nobody_up(multi, monkeypatch) -> None:
    """A client that sends its request a byte at a time (slowloris) is cut off, and the
    page loads of everyone else go on meanwhile."""
    from afe_lab.server import front

    monkeypatch.setattr(front, "REQUEST_SECONDS", 1.0)
    slow = [socket.create_connection(("127.0.0.1", multi.port), 10.0) for _ in range(20)]
    for s in slow:
        s.sendall(b"GET / HTTP/1.1\r\nHost: x\r\n")  # never finished
    t0 = time.monotonic()
    assert location(multi.port)[0] == 302
    assert time.monotonic() - t0 < 0.5
    time.sleep(1.5)
    for s in slow:
        assert s.recv(100) == b"", "a half-open request was not cut off"
        s.close()


def test_a_killed_lab_process_is_restarted_and_its_students_told(multi, caplog) -> None:
    """A lab process that dies: new students go to the other one at once; it is logged
    and started again on the same port, where the page's reconnect finds a lab that says
    it restarted."""
    import logging

    logger = logging.getLogger("afe_lab.server")
    logger.addHandler(caplog.handler)
    caplog.set_level(logging.INFO, logger="afe_lab.server")
    try:
        dead = multi.workers[0]
        port, restarts = dead.port, dead.restarts
        dead.process.kill()
        dead.process.join(10.0)
        for _ in range(3):
            assert location(multi.port) == (302, f"http://127.0.0.1:{multi.ports[1]}/")
        assert wait_until(lambda: dead.restarts == restarts + 1 and dead.state == "ready",
                          120.0)
        assert dead.port == port and dead.process.is_alive()
        assert "stopped (exit code -9)" in caplog.text and "started again" in caplog.text
    finally:
        logger.removeHandler(caplog.handler)

    async def reconnect() -> None:
        async with Viewer(f"ws://127.0.0.1:{port}") as v:  # what the page's reconnect does
            assert await v.until(lambda v: v.told("The lab restarted"), 30.0)

    asyncio.run(reconnect())


def test_a_hung_lab_process_is_skipped_without_holding_page_loads(multi) -> None:
    hung = multi.workers[1]
    other = multi.workers[0]
    assert wait_until(lambda: hung.state == "ready" and other.state == "ready", 60.0)
    os.kill(hung.process.pid, signal.SIGSTOP)
    try:
        assert wait_until(lambda: hung.state == "hung", 10.0)
        t0 = time.monotonic()
        for _ in range(5):
            assert location(multi.port) == (302, f"http://127.0.0.1:{other.port}/")
        assert time.monotonic() - t0 < 1.0, "page loads waited for the hung process"
    finally:
        os.kill(hung.process.pid, signal.SIGCONT)
    assert wait_until(lambda: hung.state == "ready", 15.0)


def test_a_full_class_gets_a_page_that_says_so() -> None:
    from afe_lab.server.multi import MultiLab

    lab = MultiLab(port=0, processes=2, max_students=2).start()
    try:
        async def main() -> None:
            # one student in each process (a place each): the class is full
            async with Viewer(f"ws://127.0.0.1:{lab.ports[0]}") as a, \
                    Viewer(f"ws://127.0.0.1:{lab.ports[1]}") as b:
                assert await a.until(lambda v: "Pause" in v.widgets)
                assert await b.until(lambda v: "Pause" in v.widgets)
                assert await asyncio.to_thread(wait_until, lambda: all(
                    w.full for w in lab.workers), 10.0)
                conn = http.client.HTTPConnection("127.0.0.1", lab.port, timeout=10)
                conn.request("GET", "/")
                page = conn.getresponse()
                assert page.status == 503 and b"The lab is full" in page.read()

        asyncio.run(main())
    finally:
        lab.stop()


def test_serve_refuses_processes_that_make_no_sense() -> None:
    from afe_lab.errors import ConfigError
    from afe_lab.server.launch import serve

    with pytest.raises(ConfigError, match="processes"):
        serve(processes=0)
    with pytest.raises(ConfigError, match="--shared"):
        serve(shared=True, processes=2)
    with pytest.raises(ConfigError, match="reverse proxy"):
        serve(public_url="http://proxy.example/a/", processes=2)
