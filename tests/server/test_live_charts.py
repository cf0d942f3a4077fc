"""The live charts of a student's tab (server/live_charts.py), headless: what a browser
rebuilds from the feed equals, value for value, the window viser's uPlot elements were
sent whole (plots.plot_arrays), through steps, a reset, a wall moved and the window
sliding; the wire of a script equals viser's; a sent script leaves nothing behind in
viser's buffer.  The browser side runs in tests/server/test_browser.py."""

from __future__ import annotations

import base64
import re
from types import SimpleNamespace

import numpy as np
import pytest

from afe_lab.server import _viser_compat as compat
from afe_lab.server.bench import chart_updates
from afe_lab.server.live_charts import FEED, LiveCharts, chart_columns, chart_definition
from afe_lab.server.plots import WIRE_DTYPE, plot_arrays, plot_specs
from afe_lab.server.session import LabSession

pytestmark = pytest.mark.skipif(not compat.scripts_available(),
                                reason=f"viser {compat.VISER_VERSION}: no script path")

_CALL = re.compile(r'^afeLabCharts\.feed\("([0-9a-f]+)",(\d+),([01]),"([A-Za-z0-9+/=]*)",'
                   r"(null|[-+0-9.eE]+)\);$")


class _Tab:
    """A tab as LiveCharts sees it: a GUI that takes HTML, a queue of messages."""

    def __init__(self) -> None:
        self.sent: list[str] = []
        self.html: list[str] = []
        self.gui = SimpleNamespace(_websock_interface=self,
                                   add_html=lambda content: self.html.append(content) or
                                   SimpleNamespace(remove=lambda: None))

    def queue_message(self, message) -> None:
        self.sent.append(message.as_serializable_dict()["source"])


class _Browser:
    """The window-keeping of web/live_charts.js, written again in Python (float32)."""

    def __init__(self, definition: dict) -> None:
        self.window = definition["window"] + definition["slack"]
        self.m = len(definition["columns"])
        self.charts = {c["key"]: c for c in definition["charts"]}
        self.rows: list[np.ndarray] = []
        self.tail: np.ndarray | None = None
        self.wall: float | None = None
        self.feeds = 0

    def feed(self, source: str) -> None:
        match = _CALL.match(source)
        assert match, source
        _, n_charts, reset, packed, wall = match.groups()
        assert int(n_charts) == len(self.charts)
        values = np.frombuffer(base64.b64decode(packed), dtype="<f4").reshape(-1, self.m)
        if reset == "1":
            self.rows = []
        self.rows.extend(values[:-1])
        self.tail = values[-1]
        self.wall = None if wall == "null" else float(wall)
        first = float(self.tail[0]) - self.window
        self.rows = [r for r in self.rows if float(r[0]) >= first]
        self.feeds += 1

    def chart(self, key: str) -> list[np.ndarray]:
        rows = np.array([*self.rows, self.tail], dtype=np.float64)
        if len(rows) == 1:  # uPlot wants two points: the one again, a millisecond later
            rows = np.vstack([rows, rows])
            rows[1, 0] += 1e-3
        out = [rows[:, 0]]
        for s in self.charts[key]["series"]:
            if s["col"] < 0:
                out.append(np.full(len(rows), np.nan if self.wall is None else self.wall))
            else:
                out.append(rows[:, s["col"]] * np.float32(s["scale"]))
        return out


def _charts(session: LabSession) -> tuple[LiveCharts, _Tab, _Browser]:
    tab = _Tab()
    frame = session.frame()
    period = session.row_period()
    charts = LiveCharts(tab, tab.gui, plot_specs(session.sim), frame,
                        window=(session.window_rows() - 1) * period, row_period=period)
    define = next(s for s in tab.sent if s.startswith("afeLabCharts.define("))
    token, definition = re.match(r'afeLabCharts\.define\("([0-9a-f]+)", (.*)\);$',
                                 define, re.S).groups()
    assert token == charts.token
    import json

    browser = _Browser(json.loads(definition))
    for s in tab.sent:
        if s.startswith(FEED):
            browser.feed(s)
    return charts, tab, browser


def _same_as_uplot(charts: LiveCharts, browser: _Browser, session: LabSession) -> None:
    """Every chart as the browser rebuilt it equals what LivePlots would have sent."""
    frame = session.frame()
    for spec in charts.specs:
        expected = plot_arrays(spec, frame, frame.wall)
        got = browser.chart(spec.key)
        assert len(got) == len(expected)
        for k, (g, e) in enumerate(zip(got, expected, strict=True)):
            e32 = np.asarray(e, dtype=WIRE_DTYPE)
            assert g.shape == e32.shape, (spec.key, k, g.shape, e32.shape)
            scaled = k > 0 and spec.series[k - 1].scale != 1.0
            if len(frame.rows) < 2:  # the second point a millisecond on: rounded twice
                np.testing.assert_allclose(g, e32, rtol=1e-6, err_msg=f"{spec.key}[{k}]")
            elif scaled:  # Ξ̂ in mm/N: the browser scales in double, uPlot's data in float32
                np.testing.assert_allclose(g, e32, rtol=2.5e-7, err_msg=f"{spec.key}[{k}]")
            else:
                np.testing.assert_array_equal(g.astype(WIRE_DTYPE), e32,
                                              err_msg=f"{spec.key}[{k}]")


def _step_and_feed(session: LabSession, charts: LiveCharts, tab: _Tab, browser: _Browser,
                   steps: int) -> int:
    session.sim.step(steps)
    before = len(tab.sent)
    frame = session.frame()
    charts.update(frame, frame.wall)
    for s in tab.sent[before:]:
        browser.feed(s)
    return len(tab.sent) - before


def test_the_browser_rebuilds_every_window_that_uplot_was_sent_whole() -> None:
    session = LabSession("paper-sim1")
    charts, tab, browser = _charts(session)
    assert tab.sent[0].startswith("if (!window.afeLabCharts)")  # the code, once
    assert len(tab.html) == len(charts.specs) == 5
    assert all(f'data-afe-chart="{charts.token}/' in h for h in tab.html)
    _same_as_uplot(charts, browser, session)
    # frames 45 ms apart for 14 s: the window fills and then slides past its start
    sizes = []
    for _ in range(300):
        n = len(tab.sent)
        assert _step_and_feed(session, charts, tab, browser, 45) == 1  # one message a frame
        sizes.append(len(tab.sent[n]))
        _same_as_uplot(charts, browser, session)
    assert session.sim.t > 1.3 * session.window
    # what a frame carries is the new rows, not the window (about 14 kB whole)
    assert max(sizes[10:]) < 400, max(sizes)

    # the same frame again (the session has not stepped): nothing sent
    n = len(tab.sent)
    frame = session.latest_frame()
    charts.update(frame, frame.wall)
    assert charts.update(frame, frame.wall) is False and len(tab.sent) <= n + 1

    # a reset starts the window again (t back to 0)
    session.reset()
    assert _step_and_feed(session, charts, tab, browser, 200) == 1
    assert tab.sent[-1].split(",")[2] == "1"
    _same_as_uplot(charts, browser, session)
    for _ in range(20):
        _step_and_feed(session, charts, tab, browser, 45)
    _same_as_uplot(charts, browser, session)


def test_a_moved_wall_and_a_changed_stiffness_reach_the_charts() -> None:
    session = LabSession("paper-sim1")
    charts, tab, browser = _charts(session)
    _step_and_feed(session, charts, tab, browser, 500)
    session.apply_now({"environment.position": float(session.sim.scenario.get(
        "environment.position")) + 0.01, "environment.stiffness": 3000.0})
    for _ in range(10):
        _step_and_feed(session, charts, tab, browser, 45)
    _same_as_uplot(charts, browser, session)
    xi = browser.chart("xi_x")
    label = [s["label"] for s in browser.charts["xi_x"]["series"]].index("1/K_e") + 1
    assert xi[label][-1] == pytest.approx(1e3 / 3000, rel=1e-6)  # mm/N
    pos = browser.chart("pos_x")
    wall = [s["col"] for s in browser.charts["pos_x"]["series"]].index(-1) + 1
    assert pos[wall][-1] == pytest.approx(session.sim.scenario.get("environment.position"))


def test_the_definition_names_each_column_once_and_every_series() -> None:
    session = LabSession("paper-sim1")
    specs = plot_specs(session.sim)
    columns = chart_columns(specs)
    assert columns[0] == "t" and len(columns) == len(set(columns)) and "@wall" not in columns
    d = chart_definition(specs, 10.0, 1e-3, 140)
    assert d["slack"] == pytest.approx(5e-4) and d["columns"] == columns
    for spec, chart in zip(specs, d["charts"], strict=True):
        assert [s["label"] for s in chart["series"]] == [s.label for s in spec.series]
        for s, c in zip(spec.series, chart["series"], strict=True):
            assert c["col"] == (-1 if s.column == "@wall" else columns.index(s.column))


def test_a_script_goes_on_the_wire_as_viser_sends_it() -> None:
    script = compat._LabScript(source="afeLabCharts.drop('x');")
    theirs = compat.viser_messages.RunJavascriptMessage(source=script.source)
    assert script.as_serializable_dict() == theirs.as_serializable_dict()
    assert script.as_serializable_dict([]) == theirs.as_serializable_dict([])
    # the same key each time it is asked (the buffer asks again as it drops it)...
    assert script.redundancy_key() == script.redundancy_key()
    # ...and another script's another: none is dropped for a newer one
    other = compat._LabScript(source=script.source)
    assert other.redundancy_key() != script.redundancy_key()


def test_sent_scripts_leave_nothing_in_the_buffer() -> None:
    """viser's buffer indexes a message by its redundancy key and drops the entry once
    sent; a fresh uuid at every call (viser's own script message) would leave one."""
    import asyncio

    from viser.infra._async_message_buffer import AsyncMessageBuffer

    async def run() -> tuple[int, int]:
        buf = AsyncMessageBuffer(asyncio.get_running_loop(), persistent_messages=False)
        got = 0

        async def consume() -> None:
            nonlocal got
            async for window in buf.window_generator(client_id=0):
                got += len(window)
                if got >= 200:
                    return

        task = asyncio.create_task(consume())
        for i in range(200):
            buf.push(compat._LabScript(source=f"afeLabCharts.drop('{i}');"))
            await asyncio.sleep(0)
        await asyncio.wait_for(task, 10)
        return got, len(buf.id_from_redundancy_key) + len(buf.message_from_id)

    sent, left = asyncio.run(run())
    assert sent == 200 and left == 0


def test_the_bench_counts_a_feed_once_per_chart() -> None:
    feed = b'\xd9\x30afeLabCharts.feed("0123abcd",5,0,"AAAA",null);'
    assert chart_updates(feed) == 5
    assert chart_updates(feed + feed) == 5  # two feeds in one frame: drawn once
    assert chart_updates(b"GuiUpdateMessage\xa4data\xa4data") == 2
    assert chart_updates(b"SetOrientationMessage") == 0
    # the chart code itself names the function in its comments: no update, no error
    assert chart_updates(b"// afeLabCharts.feed(token, nCharts, reset, packed, wall)") == 0
