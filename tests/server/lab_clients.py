"""Headless lab clients for the server tests: raw websocket clients that speak viser's
protocol (``afe_lab.server.bench.student``), each on a thread of its own."""

from __future__ import annotations

import asyncio
import socket
import threading


def client_thread(url: str, seconds: float, out: dict, share: bool = False) -> threading.Thread:
    """A started thread running one student on ``url`` for ``seconds``; it fills ``out``."""
    from afe_lab.server.bench import student

    th = threading.Thread(target=lambda: asyncio.run(student(url, seconds, out, share)),
                          daemon=True)
    th.start()
    return th


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


class Viewer:
    """A headless client that speaks viser's protocol and keeps what the server sent: the
    GUI widgets (uuid by label, and their messages) and the notifications.

    ``async with Viewer(url, origin=…, headers=…) as v:`` connects and reports a camera
    (when viser considers a client connected); ``await v.until(predicate)`` reads
    messages until ``predicate(v)`` holds; ``await v.send(message)`` sends one.
    """

    def __init__(self, url: str, origin: str | None = None,
                 headers: dict[str, str] | None = None) -> None:
        self.url = url
        self.origin = origin
        self.headers = headers or {}
        self.widgets: dict[str, str] = {}  # label -> uuid (the last one with that label)
        self.messages: dict[str, dict] = {}  # uuid -> the message that added it
        self.notifications: list[tuple[str, str]] = []
        self.types: dict[str, int] = {}
        self.closed = False

    async def __aenter__(self) -> Viewer:
        import websockets
        import zstandard

        from afe_lab.server._viser_compat import websocket_subprotocol
        from afe_lab.server.bench import _camera_message

        self._zstd = zstandard.ZstdDecompressor()
        self._cm = websockets.connect(self.url, origin=self.origin, proxy=None,
                                      additional_headers=self.headers or None,
                                      subprotocols=[websocket_subprotocol()],
                                      max_size=None, compression=None)
        self.ws = await self._cm.__aenter__()
        await self.ws.send(_camera_message())
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self._cm.__aexit__(*exc)

    async def send(self, message: dict) -> None:
        import msgspec

        await self.ws.send(msgspec.msgpack.encode(message))

    def _take(self, frame: bytes) -> None:
        import msgspec

        from afe_lab.server.bench import _payload

        inner = msgspec.msgpack.decode(_payload(frame, self._zstd))
        for m in inner["messages"]:
            kind = m.get("type", "")
            self.types[kind] = self.types.get(kind, 0) + 1
            props = m.get("props") or {}
            if kind.startswith("Gui") and "uuid" in m and "label" in props:
                self.widgets[props["label"]] = m["uuid"]
                self.messages[m["uuid"]] = m
            if kind == "NotificationShowMessage":
                self.notifications.append((props.get("title", ""), props.get("body", "")))

    async def until(self, predicate, timeout: float = 20.0) -> bool:
        import websockets

        loop = asyncio.get_running_loop()
        end = loop.time() + timeout
        while not predicate(self):
            left = end - loop.time()
            if left <= 0:
                return False
            try:
                frame = await asyncio.wait_for(self.ws.recv(), min(left, 0.25))
            except TimeoutError:
                continue
            except websockets.exceptions.ConnectionClosed:
                self.closed = True
                return bool(predicate(self))
            self._take(frame)
        return True

    async def pump(self, seconds: float) -> None:
        await self.until(lambda v: False, seconds)

    def told(self, *words: str) -> bool:
        """Whether a notification's title and body contain every word."""
        return any(all(w in f"{t} {b}" for w in words) for t, b in self.notifications)
