"""The terminal UI flown with Textual's Pilot: keys pressed, the vehicle's state checked. A
rectangle and a mission from the keyboard, a mission over a bad radio, actions refused and
why, quitting and the kill asking first.

The flights run on the embedded simulated vehicle in fast mode (lockstep), so a whole
rectangle takes seconds."""

from __future__ import annotations

import asyncio
import json
import math

import numpy as np
from textual.widgets import Input, Select

from common.mavlink.impair import parse_impairment
from common.mavlink.px4 import Px4Mode
from groundstation.console.message_log import LogKind
from groundstation.console.operator import Operator
from groundstation.tui.app import HummingbirdApp
from groundstation.tui.screens.confirm import ConfirmScreen
from groundstation.tui.screens.param import ParamScreen
from groundstation.tui.widgets.status_bar import StatusBar
from groundstation.tui.widgets.trajectory_form import TrajectoryForm
from sim.server import ServerConfig
from tests.tui.conftest import airborne, connected, plain, tel, wait_for


async def test_fly_a_rectangle_from_the_keyboard(fast):
    app, op = fast
    async with app.run_test(size=(120, 40)) as pilot:
        await connected(pilot, op)
        # the parameter dialog: stop the vehicle disarming 10 s after arming on the ground
        await pilot.press("p")
        assert isinstance(app.screen, ParamScreen)
        app.screen.query_one("#param-name", Input).value = "COM_DISARM_PRFLT"
        await pilot.pause()
        assert "COM_DISARM_PRFLT is 10 now" in str(app.screen.query_one("#param-hint").render())
        # one key at a time: the focus moves to the value field before "0" is typed
        await pilot.press("enter")
        await wait_for(
            pilot,
            lambda: app.focused is not None and app.focused.id == "param-value",
            10,
            "the value field",
        )
        await pilot.press("0")
        await wait_for(
            pilot,
            lambda: app.screen.query_one("#param-value", Input).value == "0",
            10,
            "the value typed",
        )
        await pilot.press("enter")
        await wait_for(pilot, lambda: "COM_DISARM_PRFLT = 0" in app.last_action, 10, "set")
        assert op.parameters["COM_DISARM_PRFLT"] == 0
        await pilot.press("a")
        assert isinstance(app.screen, ConfirmScreen)  # the motors would start: asked first
        await pilot.press("y")
        await wait_for(pilot, lambda: tel(op).armed, 20, "arming")
        assert "arm: accepted" in app.last_action
        await pilot.pause(0.5)
        assert tel(op).armed
        await airborne(pilot, op)
        await pilot.press("2")
        form = app.query_one(TrajectoryForm)
        app.query_one("#traj-kind", Select).value = "rectangle"
        await pilot.pause()
        form.set_value("length", "4")
        form.set_value("width", "3")
        await pilot.pause()
        assert form.plan is not None and form.plan.key == "rectangle"
        await pilot.press("1", "s")
        await wait_for(
            pilot,
            lambda: op.state().trajectory == "rectangle" and tel(op).mode == Px4Mode.OFFBOARD,
            30,
            "offboard",
        )
        await wait_for(
            pilot,
            lambda: (p := op.state().progress) is not None and p[0] >= p[1],
            120,
            "the rectangle's end",
        )
        st = op.state()
        flown = st.track[~np.isnan(st.track[:, 4])]
        errors = np.hypot(*(flown[:, 1:3] - flown[:, 4:6]).T)
        xy = flown[:, 1:3] - st.home[:2]
        assert errors.max() < 0.8, errors.max()
        assert np.ptp(xy[:, 0]) > 3.5 and np.ptp(xy[:, 1]) > 2.5  # it went round
        await wait_for(
            pilot,
            lambda: any("rectangle finished" in m.text for m in op.messages.since(0)[1]),
            5,
            "the end in the log",
        )
        app.query_one("#traj-kind", Select).value = "hover"
        await pilot.pause()
        await pilot.press("s")  # the rectangle is over: s flies the form, it does not pause
        await wait_for(pilot, lambda: op.state().trajectory == "hover", 10, "the hover")
        assert not op.state().paused
        await pilot.press("l")
        await wait_for(pilot, lambda: not tel(op).armed, 120, "landing and disarming")
        assert tel(op).pos_enu[2] - st.home[2] < 0.3
        await wait_for(pilot, lambda: op.record.log is None, 10, "the log's end")
    logs = list((op.log_dir).glob("*-console"))
    assert len(logs) == 1
    summary = json.loads((logs[0] / "summary.json").read_text())
    assert summary["status"] == "disarmed" and summary["source"] == "terminal UI"
    assert summary["parameters"]["HB_VEL_P"] > 0 and summary["parameters"]["COM_DISARM_PRFLT"] == 0
    assert (logs[0] / "flight.tlog").stat().st_size > 100_000


async def test_refused_actions_say_why(fast):
    app, op = fast
    async with app.run_test(size=(100, 30)) as pilot:
        await connected(pilot, op)
        for key, reason in (
            ("s", "not flying: take off first"),
            ("l", "not armed"),
            ("d", "not armed"),
            ("x", "no mission is flying"),
            ("m", "open one in the mission tab first"),
            ("h", "not armed"),
        ):
            await pilot.press(key)
            await wait_for(pilot, lambda r=reason: r in app.last_action, 10, reason)
            assert app.query_one("#action").has_class("-refused")
        refusals = [m.text for m in op.messages.since(0)[1] if m.kind == LogKind.REFUSED]
        assert len(refusals) == 6 and "not flying" in refusals[0]  # logged, in order
        assert not tel(op).armed


async def test_actions_before_connecting_are_refused(offline):
    app, _ = offline
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("a")
        await wait_for(pilot, lambda: "not connected (press c)" in app.last_action, 5, "refusal")
        assert "not connected" in str(app.query_one(StatusBar).render())


async def test_quitting_while_armed_asks_first(fast):
    app, op = fast
    async with app.run_test(size=(100, 30)) as pilot:
        await connected(pilot, op)
        await asyncio.to_thread(op.set_param, "COM_DISARM_PRFLT", 0)
        await pilot.press("a", "a")
        await wait_for(pilot, lambda: tel(op).armed, 20, "arming")
        await pilot.press("q")
        await pilot.pause()
        assert isinstance(app.screen, ConfirmScreen)
        await pilot.press("n")
        await pilot.pause()
        assert not isinstance(app.screen, ConfirmScreen) and app.is_running
        assert "quit cancelled" in app.last_action
        await pilot.press("q")
        await pilot.pause()
        await pilot.press("y")
        await pilot.pause()
        assert not app.is_running
    op.close()  # as the console does on its way out: the flight's log says how it ended
    (summary,) = op.log_dir.glob("*/summary.json")
    assert json.loads(summary.read_text())["status"] == "console closed while armed"


async def test_quitting_disarmed_does_not_ask(offline):
    app, _ = offline
    async with app.run_test() as pilot:
        await pilot.press("q")
        await pilot.pause()
        assert not app.is_running


async def test_kill_asks_then_always_goes_out(fast):
    app, op = fast
    async with app.run_test(size=(100, 30)) as pilot:
        await connected(pilot, op)
        await airborne(pilot, op)
        await pilot.press("k")
        await pilot.pause()
        assert isinstance(app.screen, ConfirmScreen)
        await pilot.press("escape")
        await pilot.pause()
        assert tel(op).armed and "kill cancelled" in app.last_action
        await pilot.press("k", "h")  # the operator changes his mind: a hold instead
        await wait_for(pilot, lambda: "hold: accepted" in app.last_action, 10, "the hold")
        assert not isinstance(app.screen, ConfirmScreen) and tel(op).armed
        # ctrl+k works with a text field focused, where a plain k would be typed
        await pilot.press("2")
        app.query_one("#hover-duration", Input).focus()
        await pilot.press("ctrl+k")
        await pilot.pause()
        assert isinstance(app.screen, ConfirmScreen)
        await pilot.press("k")
        await wait_for(pilot, lambda: not tel(op).armed, 20, "the motors to stop")
        assert "kill sent" in app.last_action


async def test_a_mission_from_the_mission_panel(fast):
    app, op = fast
    async with app.run_test(size=(120, 40)) as pilot:
        await connected(pilot, op)
        await pilot.press("3")
        panel = app.query_one("#missions")
        assert panel.open("tests/data/missions/bad_type.toml") is None
        assert "bad_type.toml" in str(app.query_one("#mission-error").render())
        mission = panel.open("missions/rectangle.toml")
        assert mission is not None
        await pilot.press("m", "m")
        await wait_for(pilot, lambda: op.mission_running, 10, "the mission's start")
        await pilot.press("t", "t")  # the console's actions wait while a mission flies
        await wait_for(pilot, lambda: "abort it first" in app.last_action, 10, "refusal")
        await wait_for(
            pilot, lambda: op.state().mission_result is not None, 180, "the mission's end"
        )
        result = op.state().mission_result
        assert result.outcome.value == "completed" and result.checks
        await pilot.pause(0.3)
        view = plain(app.query_one("#mission-view").content)
        assert "checks passed" in view and result.checks[0].check in view
        await wait_for(pilot, lambda: op.record.log is None, 20, "the log's end")
    logs = list(op.log_dir.glob(f"*-{mission.name}"))
    summary = json.loads((logs[0] / "summary.json").read_text())
    assert summary["status"] == "completed" and len(summary["checks"]) == len(result.checks)


async def test_a_mission_over_a_bad_radio_from_the_console(tmp_path):
    impair = parse_impairment("loss=10%,duplicate=1%,reorder=1%,seed=4")  # both ways
    op = Operator(speed=math.inf, log_dir=None, sim=ServerConfig(seed=4), impairment=impair)
    app = HummingbirdApp(op)
    try:
        async with app.run_test(size=(120, 40)) as pilot:
            await connected(pilot, op)
            await pilot.press("3")
            assert app.query_one("#missions").open("missions/smoke.toml") is not None
            await pilot.press("m", "m")
            await wait_for(
                pilot, lambda: op.state().mission_result is not None, 180, "the mission's end"
            )
            result = op.state().mission_result
            assert result.outcome.value == "completed" and result.passed, result.reason
            came = op.session.vehicle.server.endpoint.counters.setpoints
            assert 0.85 * result.stream.sent < came < 0.95 * result.stream.sent  # a tenth lost
    finally:
        op.close()
