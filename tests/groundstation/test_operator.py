"""The operator without its screen: the API the UI uses (in this process, and through the
remote proxy in a process of its own, as `groundstation` runs it), refusals that land in the
message log once, and a trajectory paused and resumed on the simulated vehicle in lockstep."""

from __future__ import annotations

import contextlib
import inspect
import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

import groundstation.console.actions as actions_module
from common.mavlink.dialect import LandedState
from common.mavlink.px4 import Px4Mode
from groundstation.console.api import API, OperatorApi, Refused
from groundstation.console.context import ConsoleContext
from groundstation.console.host import EXPOSED, RemoteOperator
from groundstation.console.message_log import LogKind
from groundstation.console.modes import Mode
from groundstation.console.operator import Operator
from groundstation.console.trajectory import TrajectoryControl
from groundstation.flight.player import TrajectoryPlayer
from groundstation.flight.watch import FlightWatch
from groundstation.link.telemetry import VehicleTelemetry
from groundstation.link.vehicle_link import LinkState
from groundstation.mission.settings import Safety
from groundstation.trajectories import GoTo
from groundstation.trajectories.catalog import plan
from sim.server import ServerConfig


def test_the_operator_and_its_remote_proxy_expose_the_whole_api():
    assert set(API) == set(EXPOSED)
    for name in API:
        ours = inspect.signature(getattr(Operator, name))
        theirs = inspect.signature(getattr(OperatorApi, name))
        assert list(ours.parameters) == list(theirs.parameters), name


def hover(op: Operator, duration: str):
    """The form's plan of a hover where the vehicle is."""
    st = op.state()
    return plan("hover", {"duration": duration}, st.start_point, st.fence, st.max_speed)


def refusals(op: Operator) -> list[str]:
    return [m.text for m in op.state().messages if m.kind == LogKind.REFUSED]


def test_a_refusal_is_logged_once_by_the_operator():
    op = Operator(log_dir=None)
    with pytest.raises(Refused, match="not connected"):
        op.arm()
    with pytest.raises(Refused):  # the trajectory part's refusal: one line
        op.start_plan(hover(op, "10"))
    assert refusals(op) == ["arm: not connected (press c)", "start: not connected (press c)"]


def test_the_remote_operator_answers_in_its_own_process(tmp_path):
    op = RemoteOperator(
        None, math.inf, sim=ServerConfig(), log_dir=None, log_file=tmp_path / "console.log"
    )
    try:
        assert op.pid is not None
        st = op.api.state()
        assert not st.connected and st.message_count == 0
        with pytest.raises(Refused, match="not connected") as info:
            op.api.takeoff()
        assert info.value.noted  # whole, as raised there
        op.api.note(LogKind.INFO, "from the screen")
        st = op.api.state(0, 0)
        assert [m.text for m in st.messages] == [
            "take-off: not connected (press c)",
            "from the screen",
        ]
        assert op.api.state(0, st.message_count).messages == []  # only what is new
        with pytest.raises(AttributeError):
            op.api.session  # type: ignore[attr-defined]  # noqa: B018 - not in the API
    finally:
        op.shutdown()


def wait(what: str, condition, seconds: float = 60.0) -> None:
    end = time.monotonic() + seconds
    while not condition():
        if time.monotonic() > end:
            raise AssertionError(f"no {what} within {seconds:g} s")
        time.sleep(0.01)


@pytest.fixture
def grounded():
    """An operator on the simulated vehicle in lockstep, connected, on the ground."""
    op = Operator(speed=math.inf, sim=ServerConfig(seed=3), log_dir=None)
    op.connect()
    yield op
    op.close()


@pytest.fixture
def flying(grounded):
    """The same, holding at 3 m after take-off."""
    op = grounded
    op.set_param("COM_DISARM_PRFLT", 0)
    op.takeoff(3.0)

    def holding() -> bool:
        tel = op.state().telemetry
        return tel.landed == LandedState.IN_AIR and tel.mode == Px4Mode.LOITER

    wait("take-off", holding)
    return op


def cross_the_arm(op: Operator, then) -> None:
    """Make the link's arm call `then()` as it returns: the operator's key crossing the
    take-off action between its ARM and its NAV_TAKEOFF."""
    assert op.session is not None
    link = op.session.link
    arm = link.arm

    def crossed(*args) -> None:
        arm(*args)
        then()

    link.arm = crossed


def test_pause_holds_the_point_and_resume_goes_on(flying):
    op = flying
    st = op.state()
    values = {"x": "6", "y": "0", "height": "3", "speed": "0.5", "hold": "2"}
    ramp = plan("goto", values, st.start_point, st.fence, st.max_speed)
    assert isinstance(ramp.trajectory, GoTo)
    ramps = [ramp.trajectory]
    op.start_plan(ramp)
    wait("the ramp's middle", lambda: (p := op.state().progress) and p[0] > 4.0)
    assert op.toggle_pause() == "paused"
    st = op.state()
    elapsed = st.progress[0]
    wait("flight time", lambda: op.state().clock > st.clock + 3.0)
    later = op.state()
    assert later.paused and later.progress[0] == pytest.approx(elapsed)
    # the setpoints hold the ramp's point at the pause, at rest
    assert later.reference.pos == pytest.approx(ramps[0].sample(elapsed).pos + later.home)
    assert np.linalg.norm(later.reference.vel) == 0.0
    assert op.toggle_pause() == "resumed"
    wait("the ramp's end", lambda: (p := op.state().progress) and p[0] >= p[1])
    end = op.state()
    assert not end.paused and end.reference.pos[0] - end.home[0] == pytest.approx(6.0)
    texts = [m.text for m in end.messages]
    assert "go-to paused" in texts and "go-to resumed" in texts
    assert op.hold() == "hold: accepted"


def test_a_kill_during_the_take_off_action_cancels_the_take_off_and_is_confirmed(grounded):
    # a take-off accepted by a killed vehicle would wait in AUTO.TAKEOFF, and climb at the
    # next arm
    op = grounded
    cross_the_arm(op, op.kill)
    with pytest.raises(Refused, match="killed: take-off cancelled"):
        op.takeoff(3.0)

    def confirmed() -> bool:
        return any("KILL confirmed" in m.text for m in op.state().messages)

    wait("the kill confirmed", confirmed)
    tel = op.state().telemetry
    assert not tel.armed and tel.mode != Px4Mode.TAKEOFF


def test_a_start_right_after_land_is_refused_and_a_landing_from_offboard_arms_again(flying):
    # `l` then `s` at once: the heartbeat still shows the old mode, and the trajectory's
    # OFFBOARD would cancel the landing; then, landed in OFFBOARD (PX4 keeps the mode), an
    # arm would be denied for want of offboard setpoints
    op = flying
    op.start_plan(hover(op, "30"))
    wait("offboard", lambda: op.state().telemetry.mode == Px4Mode.OFFBOARD)
    assert op.land() == "land: accepted"
    with pytest.raises(Refused, match="landing: hold first"):
        op.start_plan(hover(op, "10"))

    def down() -> bool:
        tel = op.state().telemetry
        return not tel.armed and tel.landed == LandedState.ON_GROUND

    wait("the landing", down)
    assert op.state().telemetry.mode == Px4Mode.OFFBOARD
    op.set_param("COM_DISARM_PRFLT", 0)
    assert op.takeoff(3.0) == "take-off to 3 m: accepted"
    wait("the take-off", lambda: op.state().telemetry.landed == LandedState.IN_AIR)


def test_a_kill_before_the_arm_goes_out_stops_the_take_off_action(grounded, monkeypatch):
    # the kill comes while the action switches the mode to arm in (a round trip): it must
    # not be "confirmed" on a disarmed vehicle that the action then arms
    op = grounded
    switch = actions_module.mode_to_arm

    def switch_then_killed(link):
        switched = switch(link)
        op.kill()
        return switched

    monkeypatch.setattr(actions_module, "mode_to_arm", switch_then_killed)
    with pytest.raises(Refused, match="kill was sent meanwhile"):
        op.takeoff(3.0)
    assert op.session is not None
    wait("flight time", lambda: op.state().clock > 2.0)
    assert not op.state().telemetry.armed
    assert op.session.vehicle.server.endpoint.commander.armed is False


def test_a_hold_pressed_as_the_take_off_arms_cancels_its_climb(grounded):
    # t then h at once: the heartbeat may not say armed yet, so the hold may be refused, but
    # the take-off must not climb after it
    op = grounded

    def hold() -> None:
        with contextlib.suppress(Refused):  # "not armed" while the heartbeat lags
            op.hold()

    cross_the_arm(op, hold)
    with pytest.raises(Refused, match="take-off cancelled by a later action"):
        op.takeoff(3.0)
    wait("flight time", lambda: op.state().clock > 3.0)
    assert op.state().telemetry.pos_enu[2] - op.home()[2] < 0.3  # no climb


def test_a_plan_flies_only_from_where_it_begins(flying):
    # the form plans as the vehicle moves; a plan from elsewhere would jump the setpoint
    op = flying
    st = op.state()
    x, y, z = st.start_point
    elsewhere = plan("hover", {"duration": "10"}, (x + 2.0, y, z), st.fence, st.max_speed)
    with pytest.raises(Refused, match=r"the vehicle is 2\.0 m from where hover was planned"):
        op.start_plan(elsewhere)
    assert op.mode == Mode.READY and op.state().trajectory is None
    assert op.start_plan(hover(op, "10")) == "flying hover"
    assert op.mode == Mode.TRAJECTORY


class _Link:
    def __init__(self, tel) -> None:
        self.telemetry, self.state = tel, LinkState.CONNECTED


class _Streamer:
    source: object = None

    def set_source(self, source) -> None:
        self.source = source


def _flying_trajectory(**changes):
    """GIVEN a console's trajectory part flying a hover in offboard (no vehicle: fakes)."""
    tel = VehicleTelemetry(mode=Px4Mode.OFFBOARD, armed=True, landed=LandedState.IN_AIR)
    tel.pos_enu, tel.vel_enu = np.array([0.0, 0.0, 3.0]), np.zeros(3)
    ctx = ConsoleContext(Safety())
    session = SimpleNamespace(link=_Link(tel), streamer=_Streamer())
    ctx.session = session  # type: ignore[assignment]
    ctx.modes._mode = Mode.TRAJECTORY
    holds = []
    control = TrajectoryControl(ctx, lambda: holds.append(1))
    p = plan("hover", {"duration": "10"}, (0.0, 0.0, 3.0), ctx.fence, ctx.safety.max_speed)
    control.player = TrajectoryPlayer(p.trajectory, np.zeros(3), 0.0, "hover")
    control.watch = FlightWatch(p.fence, p.max_speed, np.zeros(3))
    session.streamer.source = control.player.reference
    control.tick(session, 1.0)  # seen in offboard
    for name, value in changes.items():
        setattr(tel, name, value)
    return ctx, session, control, holds


def test_a_vehicle_that_disarms_in_flight_stops_the_consoles_stream():
    ctx, session, control, holds = _flying_trajectory(armed=False)
    control.tick(session, 2.0)
    assert control.player is None and session.streamer.source is None
    assert ctx.modes.mode == Mode.READY and not holds
    assert "the vehicle disarmed in flight (no reason given): hover stopped" in [
        m.text for m in ctx.messages.since(0)[1]
    ]


def test_the_speed_limit_makes_the_console_hold_once():
    ctx, session, control, holds = _flying_trajectory(vel_enu=np.array([4.5, 0.0, 0.0]))
    for t in (2.0, 2.1, 2.2):  # the hold's own thread takes a while: one hold asked for
        control.tick(session, t)
    wait("the hold", lambda: holds == [1], 5.0)
    assert control.player is not None  # the hold's switch stops the stream, not the watch
    texts = [m.text for m in ctx.messages.since(0)[1]]
    assert texts == ["speed 4.5 m/s over the limit (4 m/s): holding"]
