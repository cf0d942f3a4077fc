"""Downloads and uploads of a session: the run as CSV (the columns of ``afe-lab run``),
the plots as a standalone HTML report (plotly.js inlined: it opens offline), the setup
as a scenario TOML, and a TOML upload that restores a setup.

Pure functions of a :class:`~afe_lab.server.session.LabSession`; no viser here.
"""

from __future__ import annotations

import re
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import tomli_w

from ..config.scenario import load_scenario
from ..config.toml_text import parse_toml
from ..errors import ConfigError, short_repr
from ..model.robot import available_robots
from .session import LabSession

#: the largest upload [bytes] (the lab refuses a larger one at the start of its transfer,
#: on its declared size: :mod:`.limits`)
MAX_UPLOAD_BYTES = 512 * 1024


def _stem(session: LabSession) -> str:
    name = re.sub(r"[^A-Za-z0-9_.-]+", "-", str(session.sim.scenario.name)).strip("-")
    return f"afe-lab-{name or 'run'}-t{session.sim.t:.0f}s"


def csv_columns(sim: Any) -> list[str]:
    """The columns of ``afe-lab run``'s trace.csv that the live trace has."""
    from ..outputs import trace_csv_columns  # imports the report's plotly: on demand

    return [c for c in trace_csv_columns(sim) if c in sim.columns]


def csv_file(session: LabSession) -> tuple[str, bytes]:
    trace = session.trace_copy()
    with session.lock:
        cols = csv_columns(session.sim)
    return _stem(session) + ".csv", trace.to_csv(columns=cols).encode("utf-8")


def toml_file(session: LabSession) -> tuple[str, bytes]:
    return _stem(session) + ".toml", session.scenario_toml().encode("utf-8")


def html_file(session: LabSession) -> tuple[str, bytes]:
    """The kept trace (the last ``ring_seconds``) as the report of ``afe-lab run``."""
    from ..report.run_report import write_report

    trace = session.trace_copy()
    with session.lock:
        sim = session.sim
        title = str(sim.scenario.get("title") or sim.scenario.name)
        text = str(sim.scenario.get("description") or "")
        summary: dict[str, Any] | None
        try:
            from ..analysis.summary import summarize

            summary = summarize(sim, trace)
        except Exception:
            summary = {"status": sim.state.status, "message": sim.state.message}
    with tempfile.TemporaryDirectory(prefix="afe-lab-") as tmp:
        path = Path(tmp) / "report.html"
        write_report(path, trace, summary, title=f"{title} (live lab, t = {sim.t:.1f} s)",
                     text=text)
        return _stem(session) + ".html", path.read_bytes()


def scenario_from_upload(name: str, content: bytes,
                         robots: Iterable[str] | None = None) -> Any:
    """A Scenario from an uploaded TOML file; ConfigError with a readable one-line message.

    An upload is a client's value: it must be complete (no ``extends``, which would name a
    file), its ``robot`` one of ``robots`` (the shipped robots' names: a path would make
    the server read its files), and its ``[lesson]`` table is dropped (the lab shows its
    own lessons' texts).  Messages name the uploaded file by the name the browser gave.
    """
    label = Path(str(name)).name[:60] or "upload"
    if len(content) > MAX_UPLOAD_BYTES:
        raise ConfigError("upload", f"file too large ({len(content)} bytes; "
                          f"limit {MAX_UPLOAD_BYTES})", label)
    try:
        text = content.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError("upload", "not a UTF-8 text file", label) from None
    raw = parse_toml(text, label)
    if raw.get("extends"):
        raise ConfigError("extends", "an uploaded scenario must be complete, without "
                          "'extends' (download one from the lab to get a full file)", label)
    shipped = list(available_robots() if robots is None else robots)
    robot = raw.get("robot", "scara")
    if not isinstance(robot, str) or robot not in shipped:
        raise ConfigError("robot", f"must be one of the lab's robots {shipped}, got "
                          f"{short_repr(robot, 60)}", label)
    raw.pop("lesson", None)
    stem = Path(label).stem or "uploaded"
    try:
        return load_scenario(stem, file_text=tomli_w.dumps(raw))
    except ConfigError as exc:  # named by the uploaded file, as the student knows it
        raise ConfigError(exc.key, exc.problem, label) from None
