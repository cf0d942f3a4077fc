"""The front of a lab served by several processes (:mod:`.multi`): a small HTTP server on
the lab's port that answers every page load with a redirect (302) to the lab process
that has room, "the lab is full" (503) when none has, or "starting" (503).

Written for a classroom's network, not trusting it:

* the redirect is built from the address the connection arrived at (the socket's, not
  the ``Host`` header, which the client writes) and the request's path, checked to be a
  plain path (``@evil.example/``, ``//evil.example``, ``http://…`` are refused: 400);
* one asyncio loop, no thread per connection: a request's head must arrive within
  :data:`REQUEST_SECONDS` and fit in :data:`MAX_HEAD_BYTES` (slowloris), and at most
  :data:`MAX_CONNECTIONS` are open at once;
* no lock is held across requests: ``pick`` answers from the lab processes' counts that
  their supervisor keeps (:mod:`.multi`), so a hung lab process delays no page load.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import re
import threading
from collections.abc import Callable
from dataclasses import dataclass

from .access import html_page

log = logging.getLogger("afe_lab.server")

#: a request's head must arrive within this [s], and fit in this many bytes
REQUEST_SECONDS = 10.0
MAX_HEAD_BYTES = 8192
#: connections open at once (more are closed at once)
MAX_CONNECTIONS = 256
_TARGET = re.compile(r"^/(?!/)[A-Za-z0-9\-._~!$&'()*+,;=:@%/?]{0,2047}$")


@dataclass(frozen=True)
class Choice:
    """Where ``pick`` sends a page load: ``port`` of a lab process, or ``full`` (all
    processes full), or neither (none is ready)."""

    port: int | None = None
    full: bool = False


def safe_target(target: str) -> str | None:
    """``target`` if it is a plain origin-form path (and query), else None."""
    return target if _TARGET.match(target) else None


def redirect_host(sockname: object) -> str:
    """The host part of a redirect: the local address the connection arrived at."""
    host = str(sockname[0]) if isinstance(sockname, tuple) and sockname else "127.0.0.1"
    if host.startswith("::ffff:") and "." in host:  # an IPv4 client on an IPv6 socket
        host = host[len("::ffff:"):]
    host = host.partition("%")[0]  # no zone index in a URL
    return f"[{host}]" if ":" in host else host


def _response(status: int, reason: str, headers: dict[str, str], body: bytes = b"") -> bytes:
    lines = [f"HTTP/1.1 {status} {reason}", *(f"{k}: {v}" for k, v in headers.items()),
             f"Content-Length: {len(body)}", "Connection: close", "", ""]
    return "\r\n".join(lines).encode("latin-1") + body


class Front:
    """The redirecting front on ``host``:``port`` (the next free port if taken; 0: any).

    Args:
        pick: where the next page load goes (:class:`Choice`); must not block.
        full_text: the "lab is full" page's text.
        starting_page: the answer while no lab process is ready, ``(status, content
            type, body)`` for a request's path (:mod:`.startup`'s progress); None: a
            plain "the lab is starting" page.
    """

    def __init__(self, host: str, port: int, pick: Callable[[], Choice],
                 full_text: str = "The lab is full: every place is taken; ask the "
                 "instructor, or reload this page in a minute.",
                 starting_page: Callable[[str], tuple[int, str, bytes]] | None = None
                 ) -> None:
        self.host = host
        self.starting_page = starting_page
        self.requested_port = int(port)
        self.pick = pick
        self.full_text = full_text
        self.port = -1
        self.open = 0
        self.refused = 0
        self.timeouts = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: asyncio.base_events.Server | None = None
        self._thread: threading.Thread | None = None

    def start(self) -> Front:
        ready = threading.Event()
        errors: list[BaseException] = []

        def run() -> None:
            loop = asyncio.new_event_loop()
            self._loop = loop
            try:
                self._server = loop.run_until_complete(self._bind())
                self.port = int(self._server.sockets[0].getsockname()[1])
            except BaseException as exc:
                errors.append(exc)
                ready.set()
                loop.close()
                return
            ready.set()
            try:
                loop.run_forever()
            finally:
                loop.run_until_complete(loop.shutdown_asyncgens())
                loop.close()

        self._thread = threading.Thread(target=run, name="afe-lab-front", daemon=True)
        self._thread.start()
        ready.wait()
        if errors:
            raise errors[0]
        return self

    async def _bind(self) -> asyncio.base_events.Server:
        first = self.requested_port
        for port in [0] if first == 0 else range(first, first + 100):
            try:
                return await asyncio.start_server(self._handle, self.host, port,
                                                  limit=MAX_HEAD_BYTES)
            except OSError:
                continue
        raise OSError(f"port: no free port from {first} to {first + 99} on {self.host}")

    def stop(self) -> None:
        loop = self._loop
        if loop is None or self._thread is None:
            return

        async def close() -> None:
            if self._server is not None:
                self._server.close()
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(self._server.wait_closed(), 2.0)
            loop.stop()

        with contextlib.suppress(RuntimeError):
            asyncio.run_coroutine_threadsafe(close(), loop)
        self._thread.join(5.0)
        self._loop = None

    async def _handle(self, reader: asyncio.StreamReader,
                      writer: asyncio.StreamWriter) -> None:
        if self.open >= MAX_CONNECTIONS:
            writer.close()
            return
        self.open += 1
        try:
            try:
                head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), REQUEST_SECONDS)
            except (TimeoutError, asyncio.IncompleteReadError, asyncio.LimitOverrunError,
                    ConnectionError):
                self.timeouts += 1
                return
            writer.write(self.answer(head, writer.get_extra_info("sockname")))
            with contextlib.suppress(ConnectionError, TimeoutError):
                await asyncio.wait_for(writer.drain(), REQUEST_SECONDS)
        finally:
            self.open -= 1
            writer.close()

    def answer(self, head: bytes, sockname: object) -> bytes:
        """The whole response to a request's head."""
        plain = {"Content-Type": "text/html; charset=utf-8", "Cache-Control": "no-store"}
        try:
            method, target, _version = head.split(b"\r\n", 1)[0].decode("latin-1").split(" ")
        except ValueError:
            self.refused += 1
            return _response(400, "Bad Request", plain, html_page("Bad request", ""))
        if method not in ("GET", "HEAD"):
            return _response(405, "Method Not Allowed", {**plain, "Allow": "GET, HEAD"})
        path = safe_target(target)
        if path is None:
            self.refused += 1
            return _response(400, "Bad Request", plain,
                             html_page("Bad request", "This is not a page of the lab."))
        choice = self.pick()
        if choice.port is not None:
            location = f"http://{redirect_host(sockname)}:{choice.port}{path}"
            return _response(302, "Found", {"Location": location, "Cache-Control": "no-store",
                                            "Referrer-Policy": "no-referrer"})
        if not choice.full and self.starting_page is not None:
            status, kind, page = self.starting_page(path)
            return _response(status, "OK" if status == 200 else "Service Unavailable",
                             {"Content-Type": kind, "Cache-Control": "no-store",
                              "Retry-After": "5"}, b"" if method == "HEAD" else page)
        title, _, text = (self.full_text if choice.full else
                          "The lab is starting: Reload this page in a few seconds."
                          ).partition(": ")
        body = b"" if method == "HEAD" else html_page(title, text)
        return _response(503, "Service Unavailable", {**plain, "Retry-After": "10"}, body)
