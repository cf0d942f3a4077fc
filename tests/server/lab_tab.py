"""One Chromium tab on a lab, for the browser tests: it opens the lab's page, waits for
the 3D canvas and the controls, finds the session the server made for it and its view."""

from __future__ import annotations

import contextlib
from pathlib import Path

from waiting import wait_until as _wait_until

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "test-artifacts"


def wait_until(predicate, timeout: float = 20.0, period: float = 0.05) -> bool:
    """:func:`waiting.wait_until` with a browser's patience."""
    return _wait_until(predicate, timeout, period)


class LabTab:
    """One browser tab on ``lab`` and the session the server made for it; with
    ``dismiss`` the notifications shown as it opened are closed."""

    def __init__(self, browser, lab, dismiss: bool = True) -> None:
        self.lab = lab
        before = set(lab.sessions)
        self.requests: list[str] = []
        self.page = browser.new_page(viewport={"width": 1600, "height": 1000})
        self.page.set_default_timeout(90_000)  # software WebGL on a busy machine is slow
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(lab.url)
        self.page.locator("canvas").first.wait_for(timeout=60_000)
        self.page.get_by_text("K_p [", exact=False).first.wait_for(timeout=60_000)
        assert wait_until(lambda: set(lab.sessions) - before, 30.0), "no session for the tab"
        (self.client_id,) = set(lab.sessions) - before
        self.session = lab.sessions[self.client_id]
        self.view = next(v for v in lab.views if v.session is self.session)
        assert wait_until(lambda: self.page.get_by_text("Connecting").count() == 0, 30.0)
        if dismiss:
            self.dismiss_notifications()

    def dismiss_notifications(self) -> None:
        for button in self.page.locator(".mantine-Notification-closeButton").all():
            with contextlib.suppress(Exception):  # it may have closed by itself
                button.dispatch_event("click", timeout=5000)

    def text(self) -> str:
        return self.page.inner_text("body")

    def chart(self, key: str) -> list[list[float | None]] | None:
        """What the tab's chart ``key`` shows now (x = t, then each series), read from
        the page's live charts (``afeLabCharts.data``); None before it has any."""
        token = self.view.plots.token
        return self.page.evaluate("([t, k]) => window.afeLabCharts ? "
                                  "afeLabCharts.data(t, k) : null", [token, key])

    def series(self, label: str) -> list[float | None]:
        """The values of the series labelled ``label`` (in any chart) the page shows (a
        view with viser's uPlot elements: what it last sent them)."""
        plots = self.view.plots
        for i, spec in enumerate(plots.specs):
            for k, s in enumerate(spec.series):
                if s.label != label:
                    continue
                if not hasattr(plots, "token"):  # LivePlots
                    return [float(v) for v in plots.handles[i].data[k + 1]]
                data = self.chart(spec.key)
                return [] if data is None else data[k + 1]
        raise AssertionError(f"no series {label!r}")

    def shot(self, name: str) -> Path:
        ARTIFACTS.mkdir(exist_ok=True)
        path = ARTIFACTS / f"{name}.png"
        self.page.screenshot(path=str(path))
        return path
