"""A lesson's ``[[lesson.controls]]`` in the lab: headless (the control set of every
shipped lesson) and through a real websocket speaking viser's protocol (lesson 08's six
controls appear with the lesson's ranges, a value outside them is refused and said so,
a locked control refuses every value, a listed lesson exposes nothing else that drives
the simulation, and a change applies live or restarts as the key demands)."""

from __future__ import annotations

import asyncio
import math

import pytest

from afe_lab import Simulation
from afe_lab.course.catalog import lesson_names, load_lesson
from afe_lab.server.controls import build_controls
from afe_lab.server.lesson_controls import (
    LESSON_GROUP,
    NAVIGATION,
    effect_of,
    is_force_waveform,
    panel_controls,
    written_key,
)
from lab_clients import Viewer
from lesson_files import all_lesson

pytestmark = pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection")

ROBOTS = ["one-link", "phantom", "scara"]
#: editable widgets that are not settings of the simulation (session, navigation, tasks)
NOT_SETTINGS = ("Speed [× real time]", "Lesson (restarts)", "Robot (resets)",
                "Your name (worksheet)")


@pytest.mark.parametrize("name", lesson_names())
def test_every_lesson_control_is_in_the_panel_as_the_lesson_says(name: str) -> None:
    lesson = load_lesson(name)
    sim = Simulation(lesson.scenario)
    cs = panel_controls(sim, ROBOTS, lesson)
    mine = [c for c in cs.controls if c.group == LESSON_GROUP]
    assert lesson.settings == "listed"  # every shipped lesson: nothing else editable
    waveform = {c.group for c in cs.controls if is_force_waveform(c)}
    assert {c.group for c in cs.controls} <= {"Run", LESSON_GROUP, NAVIGATION} | waveform
    # the desired force's waveform stays editable, one group per force axis
    assert waveform == {f"Desired force F_d{sim.task_axes[k]}" for k in sim.force_axes}
    for lc in lesson.controls:
        widgets = [c for c in mine if written_key(c) == lc.key and lc.label in c.label]
        assert widgets, f"{name}: no widget for {lc.key}"
        for c in widgets:
            assert c.strict and c.locked == lc.locked
            if lc.locked:
                assert c.kind in ("text", "checkbox", "dropdown")
                with pytest.raises(ValueError, match="locked"):
                    c.to_value(c.initial)
            elif lc.kind == "bool":
                assert c.kind == "checkbox"
            elif lc.kind == "choice":
                assert c.kind == "dropdown" and list(c.options) == [str(x) for x in lc.choices]
                with pytest.raises(ValueError, match="is not one of"):
                    c.to_value("no-such-choice")
            elif c.kind == "log_slider":
                assert lc.scale == "log"
                assert (c.min, c.max) == pytest.approx((math.log10(lc.min), math.log10(lc.max)))
                assert c.to_value(c.max) == pytest.approx(lc.max)
                with pytest.raises(ValueError, match="outside this lesson's range"):
                    c.to_value(c.max + 0.05)
            else:
                assert c.kind in ("slider", "number")
                assert (c.min, c.max) == (lc.min, lc.max)
                if lc.step:
                    assert c.step == lc.step
                assert c.to_value(lc.min) == lc.min and c.to_value(lc.max) == lc.max
                for bad in (lc.max + 0.01 * (lc.max - lc.min), lc.min - 1.0, float("nan"),
                            True):
                    with pytest.raises(ValueError):
                        c.to_value(bad)
            if not lc.locked:  # the value the widget starts at is one the simulation takes
                mode = sim.apply({lc.key: c.to_value(c.initial)})
                assert mode == effect_of(lc.key) == c.effect


def test_settings_all_adds_every_generic_control_of_a_key_the_lesson_does_not_list(
        tmp_path) -> None:
    lesson = load_lesson(all_lesson(tmp_path / "all-sim1"))
    sim = Simulation(lesson.scenario)
    cs = panel_controls(sim, ROBOTS, lesson)
    generic = build_controls(sim, ROBOTS)
    names = cs.by_name()
    for c in generic.controls:
        if c.target == ("key", "gains.K_F"):
            assert c.name not in names  # the lesson's K_F (its range) replaces it
        else:
            assert c.name in names, c.name
    assert [c.group for c in cs.controls][:3] == ["Run", LESSON_GROUP, LESSON_GROUP]
    # a plain scenario: every generic control, under its old name and label
    plain = panel_controls(sim, ROBOTS, None)
    assert [c.label for c in plain.controls if c.group != NAVIGATION] == \
        [c.label for c in generic.controls if c.target != ("robot",)]


# ------------------------------------------------------------------ the websocket


@pytest.fixture(scope="module")
def lab():
    from afe_lab.server.lab import start_server

    server = start_server("paper-phantom", port=0, verbose=False)
    yield server
    server.stop()


def kind_of(v: Viewer, label: str) -> str:
    return v.messages[v.widgets[label]]["type"]


def props(v: Viewer, label: str) -> dict:
    return v.messages[v.widgets[label]]["props"]


async def set_value(v: Viewer, label: str, value) -> None:
    await v.send({"type": "GuiUpdateMessage", "uuid": v.widgets[label],
                  "updates": {"value": value}})


def test_lesson_08_controls_appear_with_their_ranges_and_are_enforced(lab) -> None:
    lesson = load_lesson("paper-phantom")
    assert len(lesson.controls) == 7  # six editable, estimate_axes locked

    async def main() -> None:
        origin = f"http://127.0.0.1:{lab.port}"
        async with Viewer(f"ws://127.0.0.1:{lab.port}", origin=origin) as v:
            assert await v.until(lambda v: "Upload setup (TOML)" in v.widgets, 60.0)
            (session,) = lab.sessions.values()
            sim = session.sim
            filt = "de-noising filter on q̇ [rad/s] (0: off)"
            sigma, noise = "noise σ on q̇ [rad/s]", "encoder (velocity) noise"
            phi4 = "φ̂4(0), the gravity estimate (true: −13.82e-3 N·m)"
            visc = "joint friction the model does not know: viscous [N·m·s/rad]"
            gf_log, gf = "Γ_F (estimator gain) [N/m] (log scale)", "Γ_F (estimator gain) [N/m]"
            axes = "controller.estimate_axes"
            assert v.widgets.get(LESSON_GROUP), "no folder for the lesson's controls"
            for label, lo, hi in ((filt, 0.0, 300.0), (sigma, 0.0, 0.1),
                                  (phi4, -0.02, -0.01), (visc, 0.0, 0.01),
                                  (gf_log, 2.0, 4.0), (gf, 100.0, 1e4)):
                p = props(v, label)
                assert (p["min"], p["max"]) == pytest.approx((lo, hi)), label
                assert not p["disabled"], label
            assert kind_of(v, gf_log) == "GuiSliderMessage"
            assert kind_of(v, noise) == "GuiCheckboxMessage"
            assert v.messages[v.widgets[phi4]]["value"] == pytest.approx(
                sim.scenario.get("initial.phi_hat.phi4"))
            assert props(v, axes)["disabled"]
            assert v.messages[v.widgets[axes]]["value"] == "y"  # F̂ along y only

            # nothing else that drives the simulation is editable: no generic control
            generic = {c.label for c in build_controls(sim, ROBOTS).controls
                       if c.group not in ("Run",) and c.target != ("robot",)
                       and not is_force_waveform(c)}
            waveform = {c.label for c in build_controls(sim, ROBOTS).controls
                        if is_force_waveform(c)}
            assert waveform and waveform <= set(v.widgets)  # F_d: the experiment's input
            assert not generic & set(v.widgets), generic & set(v.widgets)
            ours = {filt, sigma, noise, phi4, visc, gf_log, gf}
            inputs = {label for label, uid in v.widgets.items()
                      if v.messages[uid]["type"] in (
                          "GuiSliderMessage", "GuiNumberMessage", "GuiCheckboxMessage",
                          "GuiDropdownMessage", "GuiTextMessage", "GuiVector2Message",
                          "GuiVector3Message", "GuiRgbMessage", "GuiMultiSliderMessage")
                      and not v.messages[uid]["props"].get("disabled")}
            extra = {x for x in inputs - ours - set(NOT_SETTINGS) - waveform
                     if not x.startswith("Your prediction")}
            assert not extra, f"editable beyond the lesson's controls: {extra}"

            # out of the lesson's range: refused, said so in one line, nothing changed
            before = sim.scenario.get("disturbances.noise.sigma")
            await set_value(v, sigma, 0.5)
            assert await v.until(lambda v: v.told("Value refused", "0.5", "[0, 0.1]"))
            await set_value(v, gf, 5e4)
            assert await v.until(lambda v: v.told("Value refused", "50000", "[100, 10000]"))
            await set_value(v, gf_log, 4.7)
            assert await v.until(lambda v: v.told("Value refused", "outside"))
            await set_value(v, axes, "x")
            assert await v.until(lambda v: v.told("Value refused", "locked"))
            await v.pump(0.3)
            assert session.sim.scenario.get("disturbances.noise.sigma") == before
            assert session.sim.scenario.get("gains.Gamma_F") == 1000.0
            assert session.sim.scenario.get("controller.estimate_axes") == \
                lesson.scenario.get("controller.estimate_axes")
            for _, body in v.notifications:
                assert "\n" not in body and "Traceback" not in body

            # inside the range: applied live (same run), the exact box follows the slider
            resets, t0 = session.resets, session.sim.t
            await set_value(v, gf_log, 3.5)
            assert await v.until(lambda v: session.sim.scenario.get("gains.Gamma_F")
                                 == pytest.approx(10**3.5))
            assert session.resets == resets and session.sim.t >= t0
            assert float(session.sim.gains["Gamma_F"][0]) == pytest.approx(10**3.5)
            # a structural key (the velocity filter changes the kernel's state): restarts
            await set_value(v, filt, 120.0)
            assert await v.until(lambda v: session.sim.scenario.get(
                "controller.velocity_filter") == 120.0 and session.resets > resets)
            assert await v.until(lambda v: v.told("Restarted", "controller.velocity_filter"))
            # a table entry: at the next Reset, the other entries kept
            phis = dict(session.sim.scenario.get("initial.phi_hat"))
            await set_value(v, phi4, -0.015)
            assert await v.until(lambda v: session.sim.scenario.get(
                "initial.phi_hat").get("phi4") == -0.015)
            assert {k: x for k, x in session.sim.scenario.get("initial.phi_hat").items()
                    if k != "phi4"} == {k: x for k, x in phis.items() if k != "phi4"}
            assert "initial.phi_hat" in session.frame().pending_reset

    asyncio.run(main())
