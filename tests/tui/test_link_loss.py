"""The terminal UI with a lost link, driven with Textual's Pilot: the banner and its
recovery, a downlink lost in offboard stopping the stream, an uplink cut in offboard
showing the vehicle's failsafe until the operator takes over.

These run in real time (or at 2x) against a vehicle behind a relay the test cuts."""

from __future__ import annotations

import contextlib

from textual.widgets import Select

from common.mavlink.px4 import Px4Mode
from groundstation.console.operator import Operator
from groundstation.tui.app import HummingbirdApp
from groundstation.tui.widgets.status_bar import StatusBar
from sim.server import InProcessVehicle, ServerConfig
from tests.tui.conftest import Relay, airborne, connected, tel, wait_for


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
