"""What the lab server prints: its banner, its log lines, and the noise it keeps out.

* :func:`banner` — the lesson, the mode and the URL (every network address, with a
  warning, when bound to all interfaces);
* :func:`setup_logging` — the ``afe_lab.server`` logger on stderr (``afe-lab: …``),
  and a browser closing mid-handshake as one debug line instead of a traceback;
* :func:`loop_exception_handler` — a malformed client message as one warning line;
* :func:`quiet_stdout` — viser's own banner and "Server stopped" line, swallowed;
* :func:`install_warning_filter` — viser's routine warning about a departed client,
  silenced.
"""

from __future__ import annotations

import contextlib
import io
import logging
import socket
import sys
import threading
import warnings
from collections.abc import Iterator
from typing import Any

from ..config.scenario import Scenario

log = logging.getLogger("afe_lab.server")
_STDOUT_LOCK = threading.Lock()
_malformed = 0  # malformed client messages so far (this process)


def setup_logging() -> None:
    """The lab's logger on stderr, once per process."""
    if not log.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("afe-lab: %(message)s"))
        log.addHandler(handler)
        log.setLevel(logging.INFO)
        log.propagate = False
    # A browser that closes mid-handshake makes the websockets library log a traceback
    # ("opening handshake failed"); that is normal use, not an error of the lab.
    logging.getLogger("websockets").addFilter(one_line_filter)
    logging.getLogger("websockets.server").addFilter(one_line_filter)


def one_line_filter(record: logging.LogRecord) -> bool:
    """A record with a traceback becomes one debug line (shown only at debug level)."""
    if record.exc_info:
        exc = record.exc_info[1]
        record.msg = f"{record.getMessage()} ({type(exc).__name__}: {exc})"
        record.args = None
        record.exc_info = None
        record.exc_text = None
        record.levelno, record.levelname = logging.DEBUG, "DEBUG"
        return logging.getLogger(record.name).isEnabledFor(logging.DEBUG)
    return True


def loop_exception_handler(loop: Any, context: dict[str, Any]) -> None:
    """viser's event loop: a malformed message from a client (a value of the wrong
    type, an unknown message) fails the task that handles it; say so in one line."""
    global _malformed
    _malformed += 1
    if _malformed > 20 and _malformed % 1000:  # a flood: one line per thousand
        return
    exc = context.get("exception")
    log.warning("ignored a malformed message from a client (%s)%s",
                f"{type(exc).__name__}: {exc}" if exc is not None else context.get("message"),
                f" [{_malformed} so far]" if _malformed >= 20 else "")


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """viser prints its own banner (with "localhost" even when bound elsewhere) and a
    "Server stopped" line; the lab prints its own."""
    with _STDOUT_LOCK, contextlib.redirect_stdout(io.StringIO()):
        yield


def install_warning_filter() -> None:
    """viser warns (once per client) when a handle of a client that has just left is
    written; for the lab that is routine (a tab closed mid-frame, or while its panel was
    being built), so exactly that warning is silenced."""
    warnings.filterwarnings("ignore", message=r"Queued a .* on a closed connection")


def network_addresses() -> list[str]:
    """This machine's IPv4 addresses other than loopback (no packet is sent)."""
    found: set[str] = set()
    with contextlib.suppress(OSError):
        for info in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET):
            found.add(str(info[4][0]))
    with contextlib.suppress(OSError), socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.connect(("10.254.254.254", 9))  # UDP connect: picks the outgoing interface only
        found.add(s.getsockname()[0])
    return sorted(a for a in found if not a.startswith("127.") and a != "0.0.0.0")


def banner(scenario: Scenario, shared: bool, url: str, host: str, port: int,
           how: str, instructor: str | None = None, key_required: bool = False,
           class_view: str | None = None) -> str:
    """What ``afe-lab serve`` prints: the lesson, the mode, the students' URL (with the
    launch's key when the network can reach the lab), the instructor's (``class_view``:
    the instructor's page, and in shared mode the presenter's link), and every network
    address, with a warning, when bound to all interfaces."""
    mode = "shared: one simulation, driven from the presenter's link" if shared else \
        "one simulation per browser tab"
    query = url.partition("?")[2]
    lines = [
        "",
        f"  afe-lab  lesson {scenario.name!r}: {scenario.get('title') or ''} "
        f"(robot {scenario.get('robot')})",
        f"  mode     {mode}; {how}",
        f"  open     {url}",
    ]
    if host in ("0.0.0.0", "", "::"):
        for ip in network_addresses():
            lines.append(f"           http://{ip}:{port}/{'?' + query if query else ''}"
                         "  (from other machines)")
    if class_view:
        lines.append(f"  instructor {class_view}  (the class: every student's lesson, "
                     "status and checks)")
        if shared and instructor:
            lines.append(f"  presenter  {instructor}  (drives the shared simulation)")
    elif instructor:
        lines.append(f"  instructor {instructor}")
    if host in ("0.0.0.0", "", "::"):
        lines += [
            "",
            f"  WARNING: the lab is reachable from the network (bound to {host or '0.0.0.0'}).",
        ]
    if key_required:
        lines.append("           Students need the link with its key (printed above); the "
                     "keys change at every launch. Keep the instructor's link to yourself.")
    lines += ["  stop     Ctrl-C", ""]
    return "\n".join(lines)
