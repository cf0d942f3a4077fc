"""A session's lock held by another thread, as the checks or an export hold it while
they copy its trace: :func:`lock_held`."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def lock_held(session: Any, timeout: float = 5.0) -> Iterator[None]:
    """Inside the block another thread holds ``session.lock``; it lets go at the end."""
    taken, release = threading.Event(), threading.Event()

    def hold() -> None:
        with session.lock:
            taken.set()
            release.wait(timeout)

    holder = threading.Thread(target=hold, daemon=True)
    holder.start()
    try:
        if not taken.wait(timeout):
            raise TimeoutError("the holder thread did not get the session's lock")
        yield
    finally:
        release.set()
        holder.join(timeout)
