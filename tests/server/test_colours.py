"""One colour per quantity everywhere (issue 13, item 9): real F, F̂ and F_d have the same
colour on the lab's arrows, in its header, in its live plots and in the reports' figures
(Fig. 6 and a lesson's panels)."""

from __future__ import annotations

import asyncio
import re

import numpy as np

from afe_lab import Simulation
from afe_lab.colours import ESTIMATE, REAL, REFERENCE, column_colour, rgb

#: what each quantity is called in each view, and its trace column
QUANTITIES = {"real F": "f_x", "F̂": "f_x_hat", "F_d": "f_x_des"}


def as_rgb(colour: str) -> tuple[int, int, int]:
    """``#rrggbb``, ``rgb(…)`` or ``rgba(…)`` → (r, g, b)."""
    if colour.startswith("#"):
        return rgb(colour)
    r, g, b = (int(float(v)) for v in re.findall(r"[\d.]+", colour)[:3])
    return r, g, b


def test_the_three_quantities_have_three_distinct_colours() -> None:
    assert len({REAL, ESTIMATE, REFERENCE}) == 3
    assert [column_colour(c) for c in QUANTITIES.values()] == [REAL, ESTIMATE, REFERENCE]
    assert column_colour("q_1") is None and column_colour("f_x - f_x_hat") is None


def test_arrows_live_plots_and_reports_agree() -> None:
    from afe_lab.report.lesson_plots import plots_figure
    from afe_lab.report.paper import paper_figure
    from afe_lab.server.plots import plot_specs
    from afe_lab.server.scene import ARROW_COLOURS

    sim = Simulation("paper-sim1", {"sim.duration": 0.2})
    trace = sim.run()
    # the arrows at the tool, in the scene's order real F, F̂, F_d
    arrows = {name: tuple(int(v) for v in ARROW_COLOURS[k])
              for k, name in enumerate(QUANTITIES)}
    # the live plot of the force axis
    force_plot = next(p for p in plot_specs(sim) if p.key == "force_x")
    live = {s.column: as_rgb(s.color) for s in force_plot.series}
    # Fig. 6 (the run's report)
    fig6 = {tr.name: as_rgb(tr.line.color) for tr in paper_figure(trace).data}
    fig6_by_column = {"f_x": fig6["F_x (real)"], "f_x_hat": fig6["F̂_x (AFE)"],
                      "f_x_des": fig6["F_dx"]}
    # a lesson's own panel naming the columns
    panel = type("Plot", (), {"title": "force", "unit": "N",
                              "columns": list(QUANTITIES.values())})()
    lesson = {tr.name: as_rgb(tr.line.color) for tr in plots_figure([panel], trace).data}
    for name, column in QUANTITIES.items():
        want = arrows[name]
        assert live[column] == want, (name, "live plot")
        assert fig6_by_column[column] == want, (name, "Fig. 6")
        assert lesson[column] == want, (name, "lesson panel")
    assert np.unique(ARROW_COLOURS, axis=0).shape[0] == 3


def test_the_header_names_each_arrow_in_its_colour() -> None:
    """The lab's header, as a headless client receives it, colours "real F", "F̂" and
    "F_d" as the arrows are."""
    from afe_lab.server.lab import start_server
    from afe_lab.server.scene import ARROW_COLOURS
    from lab_clients import Viewer

    lab = start_server(port=0, verbose=False)
    texts: list[str] = []

    class Reader(Viewer):
        def _take(self, frame: bytes) -> None:
            import msgspec

            from afe_lab.server.bench import _payload

            for m in msgspec.msgpack.decode(_payload(frame, self._zstd))["messages"]:
                props = m.get("props") or {}
                texts.extend(v for v in props.values() if isinstance(v, str) and
                             "Arrows at the tool" in v)
            super()._take(frame)

    async def read() -> None:
        async with Reader(f"ws://127.0.0.1:{lab.port}") as v:
            await v.until(lambda _: bool(texts), 30.0)

    try:
        asyncio.run(read())
    finally:
        lab.stop()
    assert texts, "no header arrived"
    header = texts[0]
    for k, name in enumerate(("real F", "F̂ (AFE", "F_d")):
        found = re.search(r"color:\s*(#[0-9a-fA-F]{6})'?>" + re.escape(name), header)
        assert found, (name, header)
        assert rgb(found.group(1)) == tuple(int(v) for v in ARROW_COLOURS[k]), name
