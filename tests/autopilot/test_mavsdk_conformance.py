"""MAVSDK (the PyPI package, 4.x) flies `groundstation sim`, started as a subprocess, as it
flies PX4: discovery, health, arming, take-off, offboard position and velocity, parameters,
a four-waypoint mission, landing and disarming. Every step checks what the vehicle reports,
not only that the call returned. The vehicle runs at 3x real time to keep CI short."""

import asyncio
import math
import socket
import subprocess
import sys

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.info import InfoAsync
from mavsdk.asyncio.plugins.mission import MissionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.mission import MissionItem, MissionPlan
from mavsdk.plugins.offboard import OffboardError, PositionNedYaw, VelocityNedYaw
from mavsdk.plugins.telemetry import FlightMode, LandedState

SPEED = 3.0
HOME = (31.0252, 121.4337)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def vehicle_port():
    port = free_udp_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "groundstation",
            "sim",
            "--speed",
            str(SPEED),
            "--seed",
            "7",
            "--mavlink",
            f"udpout:127.0.0.1:{port}",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    yield port
    proc.terminate()
    try:
        _, err = proc.communicate(timeout=5)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError("the vehicle did not stop within 5 s of SIGTERM") from None
    assert proc.returncode == 0, err
    assert "Traceback" not in err


WATCHED: list = []
"""The telemetry plugin of the flight under test (at most one), to say why a wait failed."""


async def until(check, timeout_s: float, what: str, poll: float = 0.1):
    """Wait (wall time) until `await check()` is truthy; returns its value."""
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout_s
    while loop.time() < end:
        value = await check()
        if value:
            return value
        await asyncio.sleep(poll)
    state = await _describe(WATCHED[-1]) if WATCHED else "unknown"
    raise AssertionError(f"timed out waiting for {what}; vehicle: {state}")


async def _describe(tel) -> str:
    pv = await tel.position_velocity_ned()
    return (
        f"mode {await tel.flight_mode()}, landed {await tel.landed_state()}, "
        f"armed {await tel.armed()}, position {pv.position}, velocity {pv.velocity}"
    )


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, timeout=240))


async def connect(port: int):
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    await mavsdk.add_any_connection(f"udpin://0.0.0.0:{port}")
    system = await mavsdk.first_autopilot(timeout_s=90.0)  # first run compiles the sim
    assert system is not None, "no autopilot discovered"
    return mavsdk, system


def test_discovery_identity_and_health(vehicle_port):
    async def scenario():
        mavsdk, system = await connect(vehicle_port)
        try:
            assert await system.is_connected()
            assert await system.has_autopilot()
            assert (await system.autopilot_type()).name == "PX4"
            assert (await system.vehicle_type()).name == "MULTICOPTER"
            tel = TelemetryAsync(system)
            health = await until(lambda: _healthy(tel), 20, "health all ok")
            assert health.is_armable
            assert await tel.flight_mode() == FlightMode.POSCTL
            version = await InfoAsync(system).get_version()
            assert version.flight_sw_major == 1 and version.flight_sw_minor >= 4
            home = await until(lambda: _home(tel), 10, "home position")
            assert home.latitude_deg == pytest.approx(HOME[0], abs=1e-4)
        finally:
            await _destroy(mavsdk)

    run(scenario())


async def _healthy(tel):
    h = await tel.health()
    ok = (
        h.is_gyrometer_calibration_ok
        and h.is_accelerometer_calibration_ok
        and h.is_magnetometer_calibration_ok
        and h.is_local_position_ok
        and h.is_global_position_ok
        and h.is_home_position_ok
    )
    return h if ok else None


async def _home(tel):
    h = await tel.home()
    return h if math.isfinite(h.latitude_deg) and h.latitude_deg != 0 else None


def square_plan(side: float, alt: float) -> MissionPlan:
    dlat = side / 110_850
    dlon = side / (111_320 * math.cos(math.radians(HOME[0])))
    corners = [(dlat, 0), (dlat, dlon), (0, dlon), (0, 0)]
    return MissionPlan(
        [
            MissionItem(
                latitude_deg=HOME[0] + a,
                longitude_deg=HOME[1] + b,
                relative_altitude_m=alt,
                speed_m_s=1.5,
                is_fly_through=False,
                acceptance_radius_m=0.5,
            )
            for a, b in corners
        ]
    )


def test_a_whole_flight(vehicle_port):
    async def scenario():
        mavsdk, system = await connect(vehicle_port)
        tel, act = TelemetryAsync(system), ActionAsync(system)
        off, par, mission = OffboardAsync(system), ParamAsync(system), MissionAsync(system)
        WATCHED[:] = [tel]
        try:
            await until(lambda: _healthy(tel), 20, "health all ok")
            # parameters: read, set, and the take-off height MAVSDK keeps in a parameter
            assert await par.get_param_float("HB_VEL_P") == pytest.approx(0.24)
            await act.set_takeoff_altitude(3.0)
            assert await act.get_takeoff_altitude() == pytest.approx(3.0)
            await par.set_param_float("HB_POS_P", 0.65)
            assert await par.get_param_float("HB_POS_P") == pytest.approx(0.65)
            assert await par.get_param_int("COM_OBL_RC_ACT") == 4
            # offboard refuses to start without a setpoint (MAVSDK checks that itself)
            with pytest.raises(OffboardError):
                await off.start()
            # arm and take off to 3 m
            await act.arm()
            await until(tel.armed, 5, "armed")
            await act.takeoff()
            await until(tel.in_air, 10, "in air")
            await until(lambda: _above(tel, 2.8), 20, "3 m")
            await until(lambda: _mode(tel, FlightMode.HOLD), 10, "hold after take-off")
            # offboard position setpoints: a 4 m square
            await off.set_position_ned(PositionNedYaw(0.0, 0.0, -3.0, 0.0))
            await off.start()
            await until(lambda: _mode(tel, FlightMode.OFFBOARD), 5, "offboard")
            for north, east in ((4, 0), (4, 4), (0, 4), (0, 0)):
                await off.set_position_ned(PositionNedYaw(north, east, -3.0, 0.0))
                await until(
                    lambda n=north, e=east: _near(tel, n, e, 0.3), 30, f"corner {north},{east}"
                )
            # velocity setpoints
            await off.set_velocity_ned(VelocityNedYaw(1.0, 0.0, 0.0, 0.0))
            await until(lambda: _moving_north(tel, 1.0, 0.15), 20, "1 m/s north")
            await off.stop()
            await until(lambda: _mode(tel, FlightMode.HOLD), 5, "hold after offboard")
            # a four-waypoint mission, then back to hold
            await mission.upload_mission(square_plan(5.0, 3.0))
            await mission.start_mission()
            await until(lambda: _mode(tel, FlightMode.MISSION), 5, "mission mode")
            await until(mission.is_mission_finished, 120, "mission finished", poll=0.5)
            progress = await mission.mission_progress()
            assert progress.current == progress.total == 4
            assert await _near(tel, 0.0, 0.0, 0.7)
            # land and disarm on its own
            await act.land()
            await until(lambda: _landed(tel), 40, "landed")
            await until(lambda: _not(tel.armed), 10, "disarmed after landing")
        finally:
            await _destroy(mavsdk)

    run(scenario())


async def _above(tel, h):
    return (await tel.position()).relative_altitude_m > h


async def _mode(tel, mode):
    return await tel.flight_mode() == mode


async def _near(tel, north, east, tol):
    p = (await tel.position_velocity_ned()).position
    return math.hypot(p.north_m - north, p.east_m - east) < tol


async def _moving_north(tel, speed, tol):
    v = (await tel.position_velocity_ned()).velocity
    return abs(v.north_m_s - speed) < tol and abs(v.east_m_s) < tol


async def _landed(tel):
    return await tel.landed_state() == LandedState.ON_GROUND


async def _not(check):
    return not await check()


async def _destroy(mavsdk):
    result = mavsdk.destroy()
    if asyncio.iscoroutine(result):
        await result
