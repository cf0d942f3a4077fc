"""Downloads and uploads of a session: CSV, TOML round trip, standalone HTML report."""

from __future__ import annotations

import re

import pytest

from afe_lab.server import export
from afe_lab.server.session import LabSession


def test_export_and_upload_round_trip() -> None:
    session = LabSession("paper-sim1")
    session.sim.apply({"gains.K_F": 6e-3})
    session.sim.step(500)
    name, data = export.csv_file(session)
    assert name.endswith(".csv")
    header = data.decode().splitlines()[0].split(",")
    assert header == export.csv_columns(session.sim)
    assert header[:5] == ["t", "x", "x_des", "f_x", "f_x_hat"]
    assert len(data.decode().splitlines()) == 501
    name, toml = export.toml_file(session)
    assert name.endswith(".toml")
    text = toml.decode()
    assert "K_F = 0.006" in text and "duration = 20.0" in text  # the lesson's end time
    scenario = export.scenario_from_upload("mine.toml", toml)
    other = LabSession("paper-sim1")
    other.replace_scenario(scenario)
    other.advance()
    assert other.sim.scenario.get("gains.K_F") == 6e-3
    assert other.values == 1
    with pytest.raises(Exception, match="malformed"):
        export.scenario_from_upload("bad.toml", b"gains = [")
    with pytest.raises(Exception, match=r"gains\.K_F"):
        export.scenario_from_upload("bad.toml", b"[gains]\nK_F = -2\n")


def test_html_report_is_standalone() -> None:
    session = LabSession("paper-sim1")
    session.sim.step(300)
    name, data = export.html_file(session)
    html = data.decode()
    assert name.endswith(".html") and "<html" in html
    assert not re.search(r"<script[^>]*\ssrc=", html), "the report loads a script"
    assert "Plotly.newPlot" in html
    assert len(data) > 1_000_000  # plotly.js is inlined
