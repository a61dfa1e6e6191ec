"""The emulated AscTec LLP, driven by a small test client: polls, CTRL_INPUT and its
scaling, the motor gesture in each of its conventions, the serial switch, the command
timeout, waypoints in GPS mode; and on a pseudo-terminal, the baud rate's pace."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest
import serial

from asctec import units
from asctec.emulator.llp import EmulatedLlp, LlpConfig
from asctec.emulator.serial_server import LlpSerialServer
from asctec.packets import (
    FM_SERIAL_ACTIVE,
    FM_SERIAL_ENABLED,
    PACKETS,
    CtrlInput,
    CurrentWay,
    ImuCalcData,
    LLStatus,
    RcData,
    Waypoint,
)
from asctec.protocol import (
    Ack,
    Frame,
    HostStreamParser,
    VehicleStreamParser,
    encode_ctrl_input,
    encode_poll,
    encode_waypoint,
    encode_waypoint_command,
)
from sim.backend import SimBackend
from sim.vehicle import SimVehicle

HOME = (31.0252, 121.4337, 5.0)
HOVER = 0.31  # collective thrust (fraction) that about holds the Hummingbird


class Client:
    """Sends bytes to an in-process LLP and reads its answers, as the bridge would."""

    def __init__(self, **config) -> None:
        self.vehicle = SimVehicle(seed=2)
        self.llp = EmulatedLlp(SimBackend(self.vehicle), HOME, LlpConfig(**config))
        self.host = HostStreamParser()
        self.reader = VehicleStreamParser()

    def send(self, data: bytes) -> list[Frame | Ack]:
        out = b"".join(self.llp.handle(c) for c in self.host.feed(data))
        return self.reader.feed(out)

    def poll(self, mask: int) -> dict[type, object]:
        return {
            type(f.packet): f.packet for f in self.send(encode_poll(mask)) if isinstance(f, Frame)
        }

    def fly(self, seconds: float, cmd: CtrlInput | None, every_ms: int = 20) -> None:
        """Send `cmd` every `every_ms` (None: nothing) for `seconds`."""
        for _ in range(round(seconds * 1000 / every_ms)):
            if cmd is not None:
                self.send(encode_ctrl_input(cmd))
            self.llp.advance(every_ms)

    def start_motors(self) -> None:
        self.fly(0.5, CtrlInput.make(0, 0, -2047, 0, 0x0C))
        self.fly(0.1, CtrlInput.make(0, 0, 0, 0, 0x0C))

    def take_off(self) -> None:
        self.start_motors()
        for _ in range(200):  # a crude height hold from the client's side, to 2 m
            z, vz = self.vehicle.truth().pos_W[2], self.vehicle.truth().vel_W[2]
            thrust = HOVER + 0.3 * (2.0 - z) - 0.3 * vz
            self.fly(0.02, CtrlInput.make(0, 0, 0, round(thrust * 4095), 0x0F))


def test_a_poll_answers_one_frame_per_bit_in_order_with_exact_sizes():
    c = Client()
    frames = c.send(encode_poll(0x03BF))
    assert [f.descriptor for f in frames] == [p.DESCRIPTOR for p in PACKETS]
    assert [len(f.data) for f in frames] == [p.size() for p in PACKETS]
    assert c.send(encode_poll(0)) == []
    status = c.poll(LLStatus.REQUEST)[LLStatus]
    assert status.cpu_load == 1000 and status.motors_on == 0
    assert status.flight_mode & FM_SERIAL_ENABLED and not status.flight_mode & FM_SERIAL_ACTIVE
    assert 11000 < status.battery_voltage_1 < 12700


def test_telemetry_at_rest_in_both_axis_conventions():
    for axes, z_sign in (("ned", -1), ("ccny", -1)):
        c = Client(axes=axes)
        c.llp.advance(500)
        imu = c.poll(ImuCalcData.REQUEST)[ImuCalcData]
        assert abs(imu.angle_roll) < 2000 and abs(imu.angle_nick) < 2000  # level, mdeg
        assert z_sign * imu.acc_z_calib == pytest.approx(10000, rel=0.05)  # 1 g
        assert abs(imu.height) < 300
    ned = Client(axes="ned")
    ned.llp.advance(200)
    assert ned.poll(ImuCalcData.REQUEST)[ImuCalcData].angle_yaw == pytest.approx(90000, abs=3000)


def test_ctrl_input_is_acknowledged_and_a_bad_checksum_is_not():
    c = Client()
    assert c.send(encode_ctrl_input(CtrlInput.make(0, 0, 0, 0, 0x0F))) == [Ack(0x17)]
    assert c.send(encode_ctrl_input(CtrlInput(0, 0, 0, 0, 0x0F, 1234))) == []
    assert c.host.counters.crc_errors == 1


@pytest.mark.parametrize(
    "gesture, start_yaw, stop_yaw",
    [("sdk", -2047, 2047), ("toggle-negative", -2047, -2047), ("toggle-positive", 2047, 2047)],
)
def test_the_motor_gesture(gesture, start_yaw, stop_yaw):
    c = Client(gesture=gesture)
    c.fly(0.1, CtrlInput.make(0, 0, start_yaw, 0, 0x0C))
    assert not c.vehicle.armed  # held too briefly
    c.fly(0.4, CtrlInput.make(0, 0, start_yaw, 0, 0x0C))
    assert c.vehicle.armed
    assert c.poll(LLStatus.REQUEST)[LLStatus].motors_on == 1
    c.fly(1.0, CtrlInput.make(0, 0, start_yaw, 0, 0x0C))
    assert c.vehicle.armed  # held on: no second toggle without neutral first
    c.fly(0.1, CtrlInput.make(0, 0, 0, 0, 0x0C))
    c.fly(0.5, CtrlInput.make(0, 0, stop_yaw, 0, 0x0C))
    assert not c.vehicle.armed


def test_no_gesture_without_the_thrust_stick_at_minimum_or_the_ctrl_bits():
    c = Client()
    c.fly(1.0, CtrlInput.make(0, 0, -2047, 800, 0x0C))
    c.fly(1.0, CtrlInput.make(0, 0, -2047, 0, 0x00))
    assert not c.vehicle.armed


def test_with_the_serial_switch_off_commands_are_ignored():
    c = Client(serial_switch=False)
    c.start_motors()
    assert not c.vehicle.armed
    assert c.llp.ignored > 0
    status = c.poll(LLStatus.REQUEST)[LLStatus]
    assert not status.flight_mode & (FM_SERIAL_ENABLED | FM_SERIAL_ACTIVE)
    assert c.poll(RcData.REQUEST)[RcData].channels_out[4] < 2048


def test_thrust_climbs_and_tilt_sticks_tilt_the_right_way():
    for axes in ("ned", "ccny"):
        c = Client(axes=axes)
        c.take_off()
        assert c.vehicle.truth().pos_W[2] == pytest.approx(2.0, abs=0.5)
        # ask for +0.15 rad of ENU roll (right wing down, as the stick's own axes say)
        pitch, roll = units.sticks_from_tilt(0.15, 0.0, axes)
        c.fly(0.3, CtrlInput.make(pitch, roll, 0, round(HOVER * 4095), 0x0F))
        r, p, _ = c.vehicle.truth().euler
        assert r == pytest.approx(0.15, abs=0.04) and abs(p) < 0.04
        imu = c.poll(ImuCalcData.REQUEST)[ImuCalcData]
        got = units.attitude_from_llp(imu.angle_nick, imu.angle_roll, imu.angle_yaw, axes)
        assert got[0] == pytest.approx(r, abs=0.03)


def test_the_yaw_stick_is_a_rate():
    c = Client()
    c.take_off()
    stick = units.yaw_rate_to_stick(math.radians(45), "ned")  # 45 deg/s counter-clockwise
    cmd = CtrlInput.make(0, 0, stick, round(HOVER * 4095), 0x0F)
    c.fly(2.0, cmd)  # the heading loop catches up
    yaw0 = c.vehicle.truth().euler[2]
    c.fly(1.0, cmd)
    turned = math.degrees(c.vehicle.truth().euler[2] - yaw0)
    assert turned == pytest.approx(45, abs=5)


def test_when_commands_stop_the_rc_pilot_holds():
    c = Client()
    c.take_off()
    c.fly(0.2, CtrlInput.make(0, 0, 0, round(0.27 * 4095), 0x0F))  # sinking slowly
    assert c.poll(LLStatus.REQUEST)[LLStatus].flight_mode & FM_SERIAL_ACTIVE
    z = c.vehicle.truth().pos_W[2]
    c.fly(3.0, None)  # silence
    assert not c.poll(LLStatus.REQUEST)[LLStatus].flight_mode & FM_SERIAL_ACTIVE
    assert c.vehicle.armed and c.vehicle.truth().pos_W[2] > z - 1.0  # held, not dropped
    assert abs(c.vehicle.truth().vel_W[2]) < 0.3


def test_waypoints_fly_in_gps_mode_only():
    acc = Client()
    acc.take_off()
    wp = Waypoint(properties=0x02 | 0x10, x=3000, y=0, height=2000, pos_acc=500).with_checksum()
    assert acc.send(encode_waypoint(wp)) == [Ack(0x17)]
    assert acc.llp.ignored == 1
    gps = Client(flight_mode="gps")
    gps.take_off()
    start = gps.vehicle.truth().pos_W.copy()
    gps.send(encode_waypoint_command("l"))  # launch: home is here
    gps.send(
        encode_waypoint(
            Waypoint(properties=0x02, x=3000, y=-2000, height=2500, pos_acc=500).with_checksum()
        )
    )
    gps.fly(1.0, None)
    assert np.linalg.norm(gps.vehicle.truth().pos_W - start) < 0.6  # stored, no goto yet
    gps.send(encode_waypoint_command("g"))
    gps.fly(8.0, None)
    here = gps.vehicle.truth().pos_W
    assert here[0] - start[0] == pytest.approx(3.0, abs=0.5)
    assert here[1] - start[1] == pytest.approx(-2.0, abs=0.5)
    assert here[2] == pytest.approx(2.5, abs=0.4)
    way = gps.poll(CurrentWay.REQUEST)[CurrentWay]
    assert way.navigation_status & 0x01 and way.distance_to_wp < 10
    gps.send(encode_waypoint_command("h"))  # come home, at this height
    gps.fly(8.0, None)
    back = gps.vehicle.truth().pos_W
    assert np.hypot(*(back[:2] - start[:2])) < 0.5 and back[2] == pytest.approx(2.5, abs=0.4)
    gps.send(encode_waypoint_command("e"))  # end flight: land here
    gps.fly(10.0, None)
    assert gps.vehicle.truth().pos_W[2] < 0.2 and not gps.vehicle.armed


def test_on_a_pty_the_line_is_paced_at_the_baud():
    v = SimVehicle(seed=3)
    v.warm_up()
    server = LlpSerialServer(EmulatedLlp(SimBackend(v), HOME), "pty", baud=57600)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    port = serial.Serial(server.address, 57600, timeout=0.05)
    reader = VehicleStreamParser()
    try:
        frames = []
        t0 = time.monotonic()
        while time.monotonic() - t0 < 2.0:  # ask for far more than fits
            port.write(encode_poll(0x03BF))
            frames += reader.feed(port.read(4096))
        elapsed = time.monotonic() - t0
        received = server.bytes_out
    finally:
        server.stop()
        thread.join(2)
        port.close()
    assert frames and all(isinstance(f, Frame) for f in frames)
    assert reader.counters.errors == 0
    rate = received / elapsed
    assert 0.8 * 5760 < rate < 1.05 * 5760, rate  # 57600 baud 8N1: 5760 bytes a second
