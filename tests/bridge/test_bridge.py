"""The bridge flying the emulated LLP: one lap of the rectangle on the modelled serial line,
and over a pseudo-terminal at 57600 baud in real time arming by the gesture, serial loss, a
gesture that does nothing, the serial switch off, a kill in the air, a bridge restarted in
flight."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from asctec.emulator.llp import EmulatedLlp, LlpConfig
from asctec.emulator.serial_server import LlpSerialServer
from autopilot.endpoint import Px4Endpoint
from bridge.backend import BridgeBackend
from bridge.kernels import prepare_kernels
from bridge.llp_link import LlpLink, open_serial
from bridge.safety import BridgeSafety
from bridge.schedule import PollSchedule
from bridge.server import CONTROL_BY
from bridge.sticks import YAW_LIMIT
from groundstation.trajectories.rectangle import Rectangle
from sim.backend import SimBackend
from sim.params import SimParams
from sim.setpoint import local_setpoint
from sim.vehicle import SimVehicle
from tests.bridge.bridge_line import ModelledLine

HOME = (31.0252, 121.4337, 5.0)


def test_a_lap_of_the_rectangle_on_the_modelled_line():
    """Deterministic and faster than real time: the bridge and the emulated LLP on a modelled
    57600 baud line fly one lap of Fig. 10's rectangle."""
    line = ModelledLine(57600, seed=10)
    b = line.backend
    try:
        assert line.run(5, lambda: b.state().estimator_ok)
        b.arm()
        assert line.run(3, lambda: b.state().armed)
        home = b.state().pos_enu.copy()
        b.set_setpoint(local_setpoint(pos=home + np.array([0, 0, 3])))
        assert line.run(15, lambda: abs(b.state().pos_enu[2] - home[2] - 3) < 0.1)
        line.run(3)
        lap = Rectangle(
            start=home + np.array([0, 0, 3]),
            length=7,
            width=5,
            speed=0.5,
            corners="round",
            corner_radius=1.0,
        )
        t0, errors = line.now, []

        def follow(t: float) -> None:
            sp = lap.sample(t - t0)
            b.set_setpoint(local_setpoint(pos=sp.pos, vel=sp.vel, acc=sp.acc, yaw=sp.yaw))
            errors.append(float(np.hypot(*(b.state().pos_enu[:2] - sp.pos[:2]))))

        line.run(lap.duration, each=follow)
        state = b.state()
    finally:
        line.close()
    print(f"modelled line: max tracking error {max(errors):.2f} m, mean {np.mean(errors):.2f} m")
    assert max(errors) < 0.8 and np.mean(errors) < 0.3
    assert abs(state.pos_enu[2] - home[2] - 3) < 0.3
    assert line.link.errors == 0 and line.link.counters.frames > 2000


# -- the bridge against the emulator on a pty --------------------------------------------


class PtyRig:
    """An emulated LLP on a pty in a thread, and a bridge backend cycling on it."""

    def __init__(self, bridge_gesture: str | None = None, **config) -> None:
        self.vehicle = SimVehicle(seed=4)
        self.vehicle.warm_up()
        self.llp = EmulatedLlp(SimBackend(self.vehicle), HOME, LlpConfig(**config))
        self.server = LlpSerialServer(self.llp, "pty", 57600)
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.thread.start()
        self.link = LlpLink(open_serial(self.server.address, 57600))
        prepare_kernels(SimParams(), "ned")  # as the bridge's server does first
        self.backend = BridgeBackend(
            self.link,
            PollSchedule(57600),
            SimParams(),
            gesture=bridge_gesture or config.get("gesture", "sdk"),
            safety=BridgeSafety(unchecked=True),
        )
        self.commands = []

    def run(self, seconds: float, until=None) -> bool:
        period = 1.0 / self.backend.schedule.rate
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.backend.poll()
            self.link.imu_fresh.wait(CONTROL_BY * period)
            self.commands.append(self.backend.control())
            if until is not None and until():
                return True
            time.sleep(0.1 * period)
        return False

    def climb(self, above: float) -> None:
        """Arm and climb towards 2 m until higher than `above`."""
        b = self.backend
        assert self.run(5, lambda: b.state().estimator_ok), "no estimate from the LLP"
        b.arm()
        assert self.run(3, lambda: b.state().armed), "the motors did not start"
        b.set_setpoint(local_setpoint(pos=(0.0, 0.0, 2.0)))
        assert self.run(10, lambda: self.vehicle.truth().pos_W[2] > above), "no climb"

    def close(self) -> None:
        self.server.stop()
        self.thread.join(2)
        self.link.close()


@pytest.fixture
def rig():
    b = PtyRig()
    yield b
    b.close()


def test_arming_by_the_gesture_and_flying_a_setpoint(rig):
    b = rig.backend
    assert rig.run(5, lambda: b.state().estimator_ok), "no estimate from the LLP"
    assert not b.state().armed
    b.arm()
    assert rig.run(3, lambda: b.state().armed), "the motors did not start"
    assert rig.vehicle.armed
    gestures = [c for c in rig.commands if abs(c.yaw) == 2047]
    assert gestures and all(c.thrust == 0 and c.ctrl == 0x0C for c in gestures)
    b.set_setpoint(local_setpoint(pos=(0.0, 0.0, 2.0), yaw=math.radians(170)))
    rig.commands.clear()
    assert rig.run(
        12,
        lambda: abs(rig.vehicle.truth().pos_W[2] - 2.0) < 0.3 and abs(b.state().vel_enu[2]) < 0.2,
    ), "no climb to 2 m"
    # the heading step asks for a fast turn: the yaw stick stays clear of the gesture
    assert max(abs(c.yaw) for c in rig.commands) <= YAW_LIMIT
    neutral = [c for c in rig.commands if c.ctrl == 0x0C]  # after the gesture
    assert neutral and all(c.yaw == 0 and c.thrust == 0 for c in neutral)
    assert all(c.ctrl == 0x0F for c in rig.commands[len(neutral) :])
    state = b.state()
    assert state.link_errors == 0 and 11.0 < state.battery.voltage < 12.7
    b.disarm()
    assert rig.run(3, lambda: not rig.vehicle.armed), "the motors did not stop"


def test_a_lost_serial_link_lets_go(rig):
    b = rig.backend
    assert rig.run(5, lambda: b.state().estimator_ok)
    rig.server.stop()  # the cable is pulled
    rig.thread.join(2)
    assert rig.run(2, lambda: b.link.lost), "the loss was not noticed"
    state = b.state()
    assert not state.estimator_ok and state.link_errors >= 1
    assert rig.commands[-1].ctrl == 0  # the R/C has the vehicle


def test_a_gesture_that_does_nothing_is_reported():
    rig = PtyRig(bridge_gesture="sdk", gesture="toggle-positive")  # the bridge's is wrong
    try:
        b = rig.backend
        assert rig.run(5, lambda: b.state().estimator_ok)
        b.arm()
        rig.run(3.5)  # 1.5 s of gesture, then a status 1 s later to judge it on
        assert not rig.vehicle.armed and not b.state().armed
        assert "did not start" in (b.switch.problem or "")
        assert "did not start" in b.take_release() and b.take_release() is None
        rig.commands.clear()
        rig.run(2.0)  # given up: no more gestures
        assert not any(abs(c.yaw) == 2047 for c in rig.commands)
    finally:
        rig.close()


def test_the_serial_switch_off_refuses_the_arm_without_a_gesture():
    rig = PtyRig(serial_switch=False)
    try:
        b = rig.backend
        assert rig.run(5, lambda: b.state().estimator_ok)
        assert b.state().vehicle_problem == "R/C serial switch off"
        b.arm()
        rig.run(1.0)
        assert b.take_release() == "R/C serial switch off"
        assert not any(abs(c.yaw) == 2047 for c in rig.commands)
    finally:
        rig.close()


def test_a_kill_in_the_air_cuts_the_thrust_at_once(rig):
    b = rig.backend
    rig.climb(1.5)
    rig.commands.clear()
    b.disarm()
    assert rig.run(3, lambda: not rig.vehicle.armed), "the motors did not stop"
    assert all(c.thrust == 0 and not c.ctrl & 0x03 for c in rig.commands)
    assert rig.vehicle.truth().pos_W[2] < 1.6  # falling


def test_a_bridge_restarted_in_flight_keeps_its_hands_off(rig):
    rig.climb(1.8)
    rig.backend = fresh = BridgeBackend(rig.link, PollSchedule(57600), SimParams())
    endpoint = Px4Endpoint(fresh, [], origin=HOME)  # its commander boots disarmed
    rig.commands.clear()
    rig.run(3, lambda: endpoint.tick() and False)
    assert fresh.state().armed  # it sees the motors turning
    assert all(c.ctrl == 0 for c in rig.commands)  # and does not command them
    assert rig.vehicle.armed and rig.vehicle.truth().pos_W[2] > 1.0  # the R/C holds
    endpoint.commander.terminate()  # a kill still works
    fresh.disarm()
    assert rig.run(3, lambda: not rig.vehicle.armed)
