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
