"""The AscTec LLP's data structures ("LL Serial 0"): layouts, descriptors, poll bits.

Each packet is a frozen dataclass whose fields are the C struct's, in order, little-endian
with the natural ARM alignment made explicit (`x` pad bytes), so `pack()` gives exactly the
bytes the LLP sends and `unpack()` reads them back. Layouts, units and sizes are those of
docs/asctec-protocol.md §1.6 and §1.8 (the manual's appendix, the CCNY copy).
Used by the frame codec (`asctec.protocol`), the emulated LLP and the bridge.

A field the bridge flies on has a plausible range (`Packet.PLAUSIBLE`: its documented range,
or what the vehicle can physically report, with a wide margin); a packet with a field beyond
it is no reading of the vehicle's, however right its CRC (a bit error the CRC missed, a
firmware fault), and `implausible()` says which (the bridge drops it: `bridge.llp_link`).
"""

from __future__ import annotations

import struct
from dataclasses import astuple, dataclass, replace
from typing import ClassVar, Self

__all__ = [
    "ACK_DESCRIPTOR",
    "CTRL_ALL",
    "CTRL_PITCH",
    "CTRL_ROLL",
    "CTRL_THRUST",
    "CTRL_YAW",
    "FM_ACC",
    "FM_EMERGENCY",
    "FM_HEIGHT",
    "FM_POS",
    "FM_SERIAL_ACTIVE",
    "FM_SERIAL_ENABLED",
    "PACKETS",
    "WP_ABSCOORDS",
    "WP_AUTOMATICGOTO",
    "WP_HEIGHTENABLED",
    "WP_YAWENABLED",
    "ControllerOutput",
    "CtrlInput",
    "CurrentWay",
    "GpsData",
    "GpsDataAdvanced",
    "ImuCalcData",
    "ImuRawData",
    "LLStatus",
    "Packet",
    "RcData",
    "Waypoint",
    "by_descriptor",
]

# LL_STATUS.flightMode bits (§1.6)
FM_ACC, FM_HEIGHT, FM_POS = 0x01, 0x02, 0x04
FM_SERIAL_ENABLED, FM_SERIAL_ACTIVE, FM_EMERGENCY = 0x20, 0x40, 0x80
# CTRL_INPUT.ctrl bits: the serial value replaces the R/C stick on that axis (§1.8.1)
CTRL_PITCH, CTRL_ROLL, CTRL_YAW, CTRL_THRUST = 0x01, 0x02, 0x04, 0x08
CTRL_ALL = 0x0F
# WAYPOINT.properties bits (§1.8.3)
WP_ABSCOORDS, WP_HEIGHTENABLED, WP_YAWENABLED, WP_AUTOMATICGOTO = 0x01, 0x02, 0x04, 0x10
ACK_DESCRIPTOR = 0x17
"""The byte the emulated LLP sends in `>a?a<` after an accepted CTRL_INPUT (PD_CTRLINPUT;
what the real LLP sends is undocumented, §8), and after a waypoint command its descriptor."""


@dataclass(frozen=True)
class Packet:
    """A struct of the LLP. Subclasses set LAYOUT (struct codes, one per field, `x` for pad
    bytes at the end), and, for telemetry, DESCRIPTOR and REQUEST (its poll bit)."""

    LAYOUT: ClassVar[str] = ""
    DESCRIPTOR: ClassVar[int] = 0
    REQUEST: ClassVar[int] = 0
    PLAUSIBLE: ClassVar[dict[str, tuple[int, int]]] = {}
    """(least, most) a field may read; fields not named: their whole C range."""

    def implausible(self) -> str | None:
        """Which field is beyond its plausible range, or None."""
        for name, (lo, hi) in self.PLAUSIBLE.items():
            value = getattr(self, name)
            if not lo <= value <= hi:
                return f"{type(self).__name__}.{name} = {value} (plausible {lo}..{hi})"
        return None

    @classmethod
    def size(cls) -> int:
        """Bytes on the wire."""
        return struct.calcsize(cls.LAYOUT)

    def pack(self) -> bytes:
        """The struct's bytes; a value out of its C type's range is a ValueError."""
        try:
            return struct.pack(self.LAYOUT, *astuple(self))
        except struct.error as exc:
            raise ValueError(f"{type(self).__name__}: {exc}") from None

    @classmethod
    def fits(cls, n: int) -> bool:
        """Whether `n` data bytes can be this struct: its size, or up to the trailing padding
        of a 4-byte-aligned C struct (the LLP's ABI is not known: RC_DATA may come as 34 or
        36). Nothing longer: the CRC does not cover the descriptor, so a frame whose
        descriptor was hit on the wire is known by its length."""
        size = cls.size()
        return size <= n <= (size + 3) & ~3

    @classmethod
    def unpack(cls, data: bytes) -> Self:
        """Read the struct from `data` (longer data is allowed: trailing padding)."""
        n = cls.size()
        if len(data) < n:
            raise ValueError(f"{cls.__name__} needs {n} bytes, got {len(data)}")
        return cls(*struct.unpack(cls.LAYOUT, bytes(data[:n])))


def _i16(v: int) -> int:
    """Two's-complement truncation to int16 (the LLP's checksums are 16-bit sums)."""
    v &= 0xFFFF
    return v - 0x10000 if v & 0x8000 else v


@dataclass(frozen=True)
class LLStatus(Packet):
    """LL_STATUS: battery, CPU load, motors and flight mode."""

    LAYOUT: ClassVar[str] = "<hhhhbbbbhh"
    DESCRIPTOR: ClassVar[int] = 0x02
    REQUEST: ClassVar[int] = 0x0001
    PLAUSIBLE: ClassVar[dict[str, tuple[int, int]]] = {
        "battery_voltage_1": (0, 30_000),  # [mV]: no pack is negative, a 6S one is 25.2 V
    }
    battery_voltage_1: int = 0  # [mV]
    battery_voltage_2: int = 0
    status: int = 0
    cpu_load: int = 0  # controller cycles per second (~1000)
    compass_enabled: int = 0
    chksum_error: int = 0
    flying: int = 0
    motors_on: int = 0
    flight_mode: int = 0  # FM_* bits
    up_time: int = 0  # time the motors are turning [s]


@dataclass(frozen=True)
class ImuRawData(Packet):
    """IMU_RAWDATA: unscaled sensor counts."""

    LAYOUT: ClassVar[str] = "<ihhhhhhhhhHI"
    DESCRIPTOR: ClassVar[int] = 0x01
    REQUEST: ClassVar[int] = 0x0002
    pressure: int = 0
    gyro_x: int = 0
    gyro_y: int = 0
    gyro_z: int = 0
    mag_x: int = 0
    mag_y: int = 0
    mag_z: int = 0
    acc_x: int = 0
    acc_y: int = 0
    acc_z: int = 0
    temp_gyro: int = 0
    temp_adc: int = 0


@dataclass(frozen=True)
class ImuCalcData(Packet):
    """IMU_CALCDATA: attitude [1/1000 deg], rates [1/64.8 deg/s], accelerations [1/10000 g],
    magnetometer, height [mm] and climb rate [mm/s]."""

    LAYOUT: ClassVar[str] = "<" + "i" * 6 + "h" * 6 + "i" * 14
    DESCRIPTOR: ClassVar[int] = 0x03
    REQUEST: ClassVar[int] = 0x0004
    PLAUSIBLE: ClassVar[dict[str, tuple[int, int]]] = {
        # documented -90000..90000 and 0..360000 [1/1000 deg]: a turn either way allowed
        "angle_nick": (-180_000, 180_000),
        "angle_roll": (-180_000, 180_000),
        "angle_yaw": (-360_000, 360_000),
        # raw 16-bit gyro counts (+-32768: +-506 deg/s), with margin
        "angvel_nick": (-100_000, 100_000),
        "angvel_roll": (-100_000, 100_000),
        "angvel_yaw": (-100_000, 100_000),
        "height": (-10_000_000, 10_000_000),  # [mm]: 10 km
        "height_reference": (-10_000_000, 10_000_000),
        # [mm/s]: 20 m/s, beyond any climb or sink of a Hummingbird (a fall from 10 m ends
        # at 14 m/s); a climb rate beyond made the bridge's height absorb 84 km (#25)
        "dheight": (-20_000, 20_000),
        "dheight_reference": (-20_000, 20_000),
    }
    angle_nick: int = 0
    angle_roll: int = 0
    angle_yaw: int = 0
    angvel_nick: int = 0
    angvel_roll: int = 0
    angvel_yaw: int = 0
    acc_x_calib: int = 0
    acc_y_calib: int = 0
    acc_z_calib: int = 0
    acc_x: int = 0
    acc_y: int = 0
    acc_z: int = 0
    acc_angle_nick: int = 0
    acc_angle_roll: int = 0
    acc_absolute_value: int = 0
    hx: int = 0
    hy: int = 0
    hz: int = 0
    mag_heading: int = 0
    speed_x: int = 0
    speed_y: int = 0
    speed_z: int = 0
    height: int = 0
    dheight: int = 0
    dheight_reference: int = 0
    height_reference: int = 0


@dataclass(frozen=True)
class RcData(Packet):
    """RC_DATA: the R/C receiver's channels (33 bytes of fields, 34 with EABI padding).
    channels_out: 0 pitch, 1 roll, 2 thrust, 3 yaw, 4 serial enable (> 2048 on), 5 mode."""

    LAYOUT: ClassVar[str] = "<" + "H" * 16 + "Bx"
    DESCRIPTOR: ClassVar[int] = 0x15
    REQUEST: ClassVar[int] = 0x0008
    PLAUSIBLE: ClassVar[dict[str, tuple[int, int]]] = {  # scaled 0..4095, with margin
        f"out{i}": (0, 8191) for i in range(8)
    }
    in0: int = 0
    in1: int = 0
    in2: int = 0
    in3: int = 0
    in4: int = 0
    in5: int = 0
    in6: int = 0
    in7: int = 0
    out0: int = 0
    out1: int = 0
    out2: int = 0
    out3: int = 0
    out4: int = 0
    out5: int = 0
    out6: int = 0
    out7: int = 0
    lock: int = 0

    @property
    def channels_out(self) -> tuple[int, ...]:
        """The scaled channels, 0..4095."""
        return tuple(astuple(self)[8:16])


@dataclass(frozen=True)
class ControllerOutput(Packet):
    """CONTROLLER_OUTPUT: attitude controller outputs and thrust, 0..200 (= -100..100 %,
    thrust 0..100 %)."""

    LAYOUT: ClassVar[str] = "<iiii"
    DESCRIPTOR: ClassVar[int] = 0x11
    REQUEST: ClassVar[int] = 0x0010
    nick: int = 0
    roll: int = 0
    yaw: int = 0
    thrust: int = 0


@dataclass(frozen=True)
class GpsData(Packet):
    """GPS_DATA: the receiver's fix. lat/lon [deg 1e7], height [mm], speed_x east and
    speed_y north [mm/s], heading [deg 1000], accuracies [mm, mm/s], status 0x03 = fix."""

    LAYOUT: ClassVar[str] = "<iiiiiiIIIIi"
    DESCRIPTOR: ClassVar[int] = 0x23
    REQUEST: ClassVar[int] = 0x0080
    PLAUSIBLE: ClassVar[dict[str, tuple[int, int]]] = {
        "latitude": (-900_000_000, 900_000_000),  # [deg 1e7]: on the globe
        "longitude": (-1_800_000_000, 1_800_000_000),
        "height": (-10_000_000, 10_000_000),  # [mm]: 10 km
        "speed_x": (-50_000, 50_000),  # [mm/s]: 50 m/s
        "speed_y": (-50_000, 50_000),
    }
    latitude: int = 0
    longitude: int = 0
    height: int = 0
    speed_x: int = 0
    speed_y: int = 0
    heading: int = 0
    horizontal_accuracy: int = 0
    vertical_accuracy: int = 0
    speed_accuracy: int = 0
    num_sv: int = 0
    status: int = 0


@dataclass(frozen=True)
class GpsDataAdvanced(GpsData):
    """GPS_DATA_ADVANCED: GPS_DATA and the LLP's fused position and speed."""

    LAYOUT: ClassVar[str] = GpsData.LAYOUT + "iiii"
    DESCRIPTOR: ClassVar[int] = 0x29
    REQUEST: ClassVar[int] = 0x0200
    latitude_best_estimate: int = 0
    longitude_best_estimate: int = 0
    speed_x_best_estimate: int = 0
    speed_y_best_estimate: int = 0


@dataclass(frozen=True)
class CurrentWay(Packet):
    """CURRENT_WAY: the waypoint navigator (navigation_status WP_NAVSTAT bits, distance
    [dm])."""

    LAYOUT: ClassVar[str] = "<BBHBBBBHH"
    DESCRIPTOR: ClassVar[int] = 0x21
    REQUEST: ClassVar[int] = 0x0100
    dummy1: int = 0
    properties: int = 0
    nr_of_wp: int = 0
    current_wp: int = 0
    current_wp_memlocation: int = 0
    status: int = 0
    dummy2: int = 0
    navigation_status: int = 0
    distance_to_wp: int = 0


@dataclass(frozen=True)
class CtrlInput(Packet):
    """CTRL_INPUT (`>*>di`): sticks pitch, roll, yaw -2047..2047, thrust 0..4095, the ctrl
    bits, and the checksum (the sum of the five plus 0xAAAA, 16 bits)."""

    LAYOUT: ClassVar[str] = "<hhhhhh"
    pitch: int = 0
    roll: int = 0
    yaw: int = 0
    thrust: int = 0
    ctrl: int = 0
    chksum: int = 0

    @staticmethod
    def checksum(pitch: int, roll: int, yaw: int, thrust: int, ctrl: int) -> int:
        """The checksum the LLP expects."""
        return _i16(pitch + roll + yaw + thrust + ctrl + 0xAAAA)

    @classmethod
    def make(cls, pitch: int, roll: int, yaw: int, thrust: int, ctrl: int) -> CtrlInput:
        """A command with its checksum filled in."""
        return cls(pitch, roll, yaw, thrust, ctrl, cls.checksum(pitch, roll, yaw, thrust, ctrl))

    @property
    def valid(self) -> bool:
        """The checksum matches."""
        return self.chksum == self.checksum(self.pitch, self.roll, self.yaw, self.thrust, self.ctrl)


@dataclass(frozen=True)
class Waypoint(Packet):
    """WAYPOINT (`>*>ws`): X, Y [mm relative, or lon/lat deg 1e7 absolute], yaw [deg 1000],
    height [mm], time to stay [1/100 s], max_speed [%], pos_acc [mm], WP_* properties."""

    LAYOUT: ClassVar[str] = "<BBHBBHHhiiii"
    wp_number: int = 1
    dummy_1: int = 0
    dummy_2: int = 0
    properties: int = 0
    max_speed: int = 100
    time: int = 0
    pos_acc: int = 2500
    chksum: int = 0
    x: int = 0
    y: int = 0
    yaw: int = 0
    height: int = 0

    def _sum(self) -> int:
        return _i16(
            0xAAAA
            + self.yaw
            + self.height
            + self.time
            + self.x
            + self.y
            + self.max_speed
            + self.pos_acc
            + self.properties
            + self.wp_number
        )

    def with_checksum(self) -> Waypoint:
        """The same waypoint with its checksum filled in."""
        return replace(self, chksum=self._sum())

    @property
    def valid(self) -> bool:
        """The checksum matches."""
        return self.chksum == self._sum()


PACKETS: tuple[type[Packet], ...] = (
    LLStatus,
    ImuRawData,
    ImuCalcData,
    RcData,
    ControllerOutput,
    GpsData,
    CurrentWay,
    GpsDataAdvanced,
)
"""Every packet a poll can ask for, in the order the emulated LLP answers (request bits
ascending, the table order of docs/asctec-protocol.md §1.5)."""

_BY_DESCRIPTOR = {p.DESCRIPTOR: p for p in PACKETS}


def by_descriptor(descriptor: int) -> type[Packet] | None:
    """The packet class of a descriptor, or None for one this codec does not know."""
    return _BY_DESCRIPTOR.get(descriptor)
