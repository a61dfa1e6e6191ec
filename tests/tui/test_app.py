"""The terminal UI driven with Textual's Pilot: keys pressed, the vehicle's state checked.

The flights run on the embedded simulated vehicle in fast mode (lockstep), so a whole
rectangle takes seconds; the link-loss test runs in real time behind a relay it cuts."""

from __future__ import annotations

import asyncio
import contextlib
import json
import math

import numpy as np
import pytest
from textual.widgets import Input, Select

from common.mavlink.dialect import LandedState, Severity
from common.mavlink.impair import parse_impairment
from common.mavlink.px4 import Px4Mode
from groundstation.console.message_log import LogKind
from groundstation.console.operator import Operator
from groundstation.tui.app import HummingbirdApp
from groundstation.tui.screens.confirm import ConfirmScreen
from groundstation.tui.screens.help import HelpScreen
from groundstation.tui.screens.param import ParamScreen
from groundstation.tui.widgets.status_bar import StatusBar
from groundstation.tui.widgets.trajectory_form import TrajectoryForm
from sim.server import InProcessVehicle, ServerConfig
from tests.tui.conftest import Relay, plain, wait_for


@pytest.fixture
def fast(tmp_path):
    """An app on the embedded simulated vehicle in fast mode, logging under tmp_path."""
    op = Operator(speed=math.inf, log_dir=tmp_path / "logs", sim=ServerConfig(seed=3))
    yield HummingbirdApp(op), op
    op.close()


@pytest.fixture
def offline():
    """An app that has not connected."""
    op = Operator(log_dir=None)
    yield HummingbirdApp(op, autoconnect=False), op
    op.close()


def tel(op):
    return op.state().telemetry


async def connected(pilot, op):
    await wait_for(pilot, lambda: op.connected and tel(op).mode is not None, 60, "connection")


async def airborne(pilot, op):
    await pilot.press("t", "t")  # the second confirms: the motors start
    await wait_for(
        pilot,
        lambda: (
            tel(op).landed == LandedState.IN_AIR
            and tel(op).mode == Px4Mode.LOITER
            and tel(op).pos_enu[2] > 2.5
        ),
        60,
        "the take-off",
    )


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


async def test_the_form_refuses_impossible_values_in_place(offline):
    app, _ = offline
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("2")
        form = app.query_one(TrajectoryForm)
        app.query_one("#traj-kind", Select).value = "rectangle"
        await pilot.pause()
        assert form.plan is not None
        form.set_value("speed", "fast")
        await pilot.pause()
        assert form.plan is None and "speed: must be a number" in form.error
        assert app.query_one("#rectangle-speed", Input).has_class("-invalid")
        assert "speed: must be a number" in str(app.query_one("#traj-status").render())
        form.set_value("speed", "0.5")
        form.set_value("corner_radius", "3")
        await pilot.pause()
        assert "corner_radius" in form.error and "does not fit" in form.error
        assert not app.query_one("#rectangle-speed", Input).has_class("-invalid")
        assert app.query_one("#rectangle-corner_radius", Input).has_class("-invalid")
        await pilot.press("s")
        await pilot.pause()
        assert "not valid" in app.last_action and "does not fit" in app.last_action
        app.query_one("#traj-kind", Select).value = "circle"
        await pilot.pause()
        form.set_value("radius", "30")
        form.set_value("period", "200")
        await pilot.pause()
        assert "geofence" in form.error
        form.set_value("radius", "2")
        form.set_value("period", "1")
        await pilot.pause()
        assert "more than the vehicle's" in form.error
        form.set_value("period", "20")
        await pilot.pause()
        assert form.plan is not None and len(form.plan.path) > 100
        # from (0, 0) above home at start angle 0: the centre is 2 m west
        radius = np.hypot(form.plan.path[:, 0] + 2.0, form.plan.path[:, 1])
        assert np.allclose(radius, 2.0, atol=1e-6)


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


async def test_the_mission_list_has_the_keys_and_a_text_field_says_it_has_them(offline):
    # an operator on the mission tab picks a mission with the arrows and Enter, then goes
    # back to the flight tab: the digits and letters must stay keys, not typed into the path
    app, _ = offline
    async with app.run_test(size=(160, 48)) as pilot:
        await pilot.press("3")
        assert app.focused is app.query_one("#mission-list")
        await pilot.press("down", "enter")
        assert "opened" in str(app.query_one("#mission-error").render())
        await pilot.press("1")
        assert app.tabs.active == "flight"
        await pilot.press("3")
        app.query_one("#mission-path", Input).focus()
        await pilot.pause(0.3)
        assert "TYPING: Esc for keys" in plain(app.status_bar.render())
        await pilot.press(*"missions/smoke.toml", "enter")
        await pilot.pause(0.3)
        assert app.focused is app.query_one("#mission-list")  # opened: keys act again
        assert "TYPING" not in plain(app.status_bar.render())


async def test_messages_written_while_their_tab_is_hidden_wrap_at_its_width(offline):
    app, op = offline
    async with app.run_test(size=(160, 48)) as pilot:
        await pilot.press("4")
        await pilot.pause(0.3)
        await pilot.press("1")
        await pilot.pause(0.3)
        op.note(LogKind.INFO, "a message written while the messages tab is hidden, not wrapped")
        await pilot.pause(0.5)
        await pilot.press("4")
        await pilot.pause(0.5)
        lines = [str(line.text) for line in app.message_log.lines]
        assert any("a message written while the messages tab is hidden" in t for t in lines)


async def test_an_alert_is_a_toast_on_every_tab_and_size(offline):
    # at 80x24 the recent messages are hidden: "KILL NOT confirmed" was on tab 4 only
    app, op = offline
    async with app.run_test(size=(80, 24)) as pilot:
        op.note(LogKind.INFO, "KILL NOT confirmed: testing", Severity.EMERGENCY)
        await pilot.pause(0.5)
        assert any("KILL NOT confirmed" in n.message for n in app._notifications)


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


async def test_help_lists_every_binding_and_the_palette_offers_the_actions(offline):
    app, _ = offline
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("question_mark")
        await pilot.pause()
        assert isinstance(app.screen, HelpScreen)
        text = plain(app.screen.keys)
        first = {}
        for b in app.BINDINGS:
            first.setdefault(b.action, b.description)
            assert (b.key_display or b.key) in text
        rows = [line.split() for line in text.splitlines()]
        for action, description in first.items():
            assert any(" ".join(r).endswith(description) for r in rows), action
        await pilot.press("escape")
        await pilot.pause()
        assert not isinstance(app.screen, HelpScreen)
        titles = {c.title for c in app.get_system_commands(app.screen)}
        assert {"Take off", "KILL", "Land", "Return", "Fly the opened mission"} <= titles


async def test_small_and_large_terminals(offline):
    app, _ = offline
    async with app.run_test(size=(80, 24)) as pilot:
        assert app.has_class("-narrow") and app.has_class("-short")
        shown = [p.id for p in app.query("#plots > PlotextPlot") if p.display]
        assert shown == ["plot-track"]
        await pilot.press("g")
        await pilot.pause()
        assert [p.id for p in app.query("#plots > PlotextPlot") if p.display] == ["plot-height"]
        await pilot.resize_terminal(160, 50)
        await pilot.pause()
        assert not app.has_class("-narrow") and not app.has_class("-short")
        assert len([p for p in app.query("#plots > PlotextPlot") if p.display]) == 3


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


async def test_a_lost_link_shows_at_once_and_recovers(tmp_path):
    vehicle = InProcessVehicle(ServerConfig(seed=1)).start()
    relay = Relay(int(vehicle.url.rsplit(":", 1)[1]))
    op = Operator(f"udpout:127.0.0.1:{relay.port}", log_dir=None)
    app = HummingbirdApp(op)
    try:
        async with app.run_test(size=(100, 30)) as pilot:
            await connected(pilot, op)
            banner = app.query_one("#banner")
            assert not banner.display
            relay.cut.set()
            await wait_for(pilot, lambda: banner.display, 6, "the banner")
            assert app.query_one(StatusBar).has_class("lost")
            assert "LINK LOST" in str(app.query_one(StatusBar).render())
            relay.cut.clear()
            await wait_for(pilot, lambda: not banner.display, 10, "the recovery")
            assert not app.query_one(StatusBar).has_class("lost")
            assert any("link lost" in m.text for m in op.messages.since(0)[1])
    finally:
        op.close()
        relay.close()
        vehicle.stop()


@contextlib.asynccontextmanager
async def hovering_behind_a_relay():
    """A hover flown in offboard from the keys, against a vehicle paced at 2x behind a
    relay the test may cut: (app, pilot, operator, relay, vehicle)."""
    vehicle = InProcessVehicle(ServerConfig(seed=2, speed=2.0)).start()
    relay = Relay(int(vehicle.url.rsplit(":", 1)[1]))
    op = Operator(f"udpout:127.0.0.1:{relay.port}", speed=2.0, log_dir=None)
    app = HummingbirdApp(op)
    try:
        async with app.run_test(size=(120, 40)) as pilot:
            await connected(pilot, op)
            await airborne(pilot, op)
            await pilot.press("2")
            app.query_one("#traj-kind", Select).value = "hover"
            await pilot.pause()
            await pilot.press("1", "s")
            await wait_for(pilot, lambda: tel(op).mode == Px4Mode.OFFBOARD, 30, "offboard")
            yield app, pilot, op, relay, vehicle
    finally:
        op.close()
        relay.close()
        vehicle.stop()


async def test_a_downlink_lost_in_offboard_stops_the_stream_so_the_vehicle_holds():
    # the ground station still reaches the vehicle but hears nothing: it must not go on
    # streaming a trajectory nobody can watch (its geofence runs on stale telemetry)
    async with hovering_behind_a_relay() as (_, pilot, op, relay, vehicle):
        relay.cut_down.set()
        await wait_for(pilot, lambda: op.player is None, 10, "the trajectory stopped")
        commander = vehicle.server.endpoint.commander
        await wait_for(pilot, lambda: commander.mode != Px4Mode.OFFBOARD, 10, "a failsafe")
        assert commander.mode in (Px4Mode.LOITER, Px4Mode.LAND)
        lines = [m.text for m in op.messages.since(0)[1]]
        assert any(t.startswith("link lost: hover stopped") for t in lines), lines[-5:]
        relay.cut_down.clear()
        await pilot.press("l")
        await wait_for(pilot, lambda: not tel(op).armed, 60, "landing and disarming")


async def test_a_cut_in_offboard_shows_the_failsafe_and_the_operator_takes_over():
    # the uplink stays cut until the vehicle holds
    async with hovering_behind_a_relay() as (app, pilot, op, relay, _):
        relay.cut_up.set()
        await wait_for(
            pilot, lambda: tel(op).mode == Px4Mode.LOITER, 10, "the vehicle's failsafe hold"
        )
        await wait_for(pilot, lambda: op.player is None, 5, "the trajectory stopped")
        lines = [m.text for m in op.messages.since(0)[1]]
        assert any("offboard setpoints lost" in t for t in lines)
        assert any(
            t.startswith("the vehicle left offboard (AUTO.LOITER: Failsafe: offboard")
            for t in lines
        ), lines[-5:]
        await wait_for(  # on the screen, in the recent messages
            pilot,
            lambda: any("left offboard" in strip.text for strip in app.recent.lines),
            5,
            "the operator told",
        )
        relay.cut_up.clear()
        await pilot.press("s")  # the operator takes over: the same trajectory again
        await wait_for(pilot, lambda: tel(op).mode == Px4Mode.OFFBOARD, 15, "offboard again")
        assert op.player is not None
        await pilot.press("l")
        await wait_for(pilot, lambda: not tel(op).armed, 60, "landing and disarming")
