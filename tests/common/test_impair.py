"""The bad radio on purpose: its spec, and what it does to what a link sends, seeded."""

from __future__ import annotations

import itertools
import select
import socket
import time

import pytest

from common.mavlink.dialect import mavlink
from common.mavlink.impair import (
    ImpairedReceiver,
    ImpairedSender,
    Impairment,
    ImpairmentError,
    parse_impairment,
)
from common.mavlink.links import Link, LinkError


class FakeWall:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_every_part_parses():
    imp = parse_impairment(
        "loss=10%,delay=50ms,jitter=20ms,duplicate=1%,reorder=1.5%,cut=30s+2s,seed=7"
    )
    assert imp == Impairment(0.1, 0.05, 0.02, 0.01, 0.015, 30.0, 2.0, 7)
    assert imp.timed and not parse_impairment("loss=5%").timed
    assert parse_impairment("loss=5%,both").both and not imp.both


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("loss=200%", "from 0% to 100%"),
        ("loss=10", "a percentage"),
        ("delay=fast", "a time such as"),
        ("delay=2min", "a time such as"),
        ("jitter=30ms,delay=10ms", "larger than the delay"),
        ("cut=30s", r"START\+LENGTH"),
        ("snow=1%", "not an impairment"),
        ("loss", "KEY=VALUE"),
        ("loss=1%,loss=2%", "given twice"),
        ("", "no impairment"),
        ("delay=90s", "at most 60 s"),
        ("seed=x", "whole number"),
        ("both,seed=3", "no impairment"),
        ("loss=1%,both,both", "given twice"),
        ("both=yes", "not an impairment"),
    ],
)
def test_a_bad_spec_is_one_line_naming_the_part(text, words):
    with pytest.raises(ImpairmentError, match=words) as info:
        parse_impairment(text)
    assert "\n" not in str(info.value)


def run(
    imp: Impairment, n: int, wall: FakeWall | None = None
) -> tuple[list[bytes], ImpairedSender]:
    out: list[bytes] = []
    sender = ImpairedSender(out.append, imp, wall or FakeWall())
    for k in range(n):
        sender.send(k.to_bytes(4, "big"))
    return out, sender


def test_loss_duplicates_and_reordering_at_their_rates_and_seeded():
    imp = Impairment(loss=0.1, duplicate=0.05, reorder=0.05, seed=3)
    out, s = run(imp, 20_000)
    assert 0.09 < s.lost / 20_000 < 0.11
    assert 0.04 < s.duplicated / 18_000 < 0.06 and 0.04 < s.reordered / 18_000 < 0.06
    assert len(out) == s.sent == 20_000 - s.lost + s.duplicated - (1 if s._held else 0)
    assert run(imp, 20_000)[0] == out  # the same seed: the same radio
    assert run(Impairment(loss=0.1, seed=4), 20_000)[0] != out
    order = [int.from_bytes(b, "big") for b in out]
    swaps = sum(1 for a, b in itertools.pairwise(order) if b < a)
    # each held one arrives right after the next one sent (alone if that one was lost)
    assert 0.85 * s.reordered < swaps <= s.reordered


def test_what_is_held_or_delayed_at_close_is_counted_lost():
    out: list[bytes] = []
    sender = ImpairedSender(out.append, Impairment(reorder=1.0, seed=1), FakeWall())
    sender.send(b"a")  # held back, waiting for the next
    sender.close()
    assert out == [] and sender.lost == 1


def test_a_write_that_fails_loses_that_unit_only():
    out: list[bytes] = []

    def write(unit: bytes) -> None:
        if unit == b"bad":
            raise RuntimeError("Set changed size during iteration")  # pymavlink's udpin
        out.append(unit)

    sender = ImpairedSender(write, Impairment(delay=0.01, seed=1))
    try:
        for unit in (b"one", b"bad", b"two"):
            sender.send(unit)
        deadline = time.monotonic() + 2.0
        while len(out) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert out == [b"one", b"two"] and sender.lost == 1  # the thread lives on
    finally:
        sender.close()


def test_a_cut_loses_everything_in_its_window():
    wall = FakeWall()
    out: list[bytes] = []
    sender = ImpairedSender(out.append, Impairment(cut_start=1.0, cut_length=2.0), wall)
    for k in range(40):
        wall.t = 0.1 * k
        sender.send(bytes([k]))
    got = [b[0] for b in out]
    assert got == [k for k in range(40) if not 1.0 <= 0.1 * k < 3.0 - 1e-9]


def test_delays_arrive_in_order_of_their_due_time():
    out: list[bytes] = []
    sender = ImpairedSender(out.append, Impairment(delay=0.02, jitter=0.01, seed=1))
    try:
        for k in range(50):
            sender.send(bytes([k]))
        deadline = time.monotonic() + 2.0
        while len(out) < 50 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert sorted(out) == [bytes([k]) for k in range(50)]  # all of them, none early
        assert out != sorted(out)  # the jitter reorders some (20 ms +- 10 ms, sent at once)
    finally:
        sender.close()


def _pair(impairment: Impairment):
    """A vehicle's udpin link and a ground station's udpout link to it, impaired."""
    vehicle = Link("udpin:127.0.0.1:0", 1, 1)
    gcs = Link(f"udpout:127.0.0.1:{vehicle.local_port()}", 255, 190, None, impairment)
    return vehicle, gcs


def _drain(link: Link, seconds: float) -> int:
    got, end = 0, time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        if select.select([link.fileno()], [], [], left)[0]:
            got += len(link.read())
    return got


def _beat(link: Link, n: int = 1) -> None:
    for i in range(n):
        link.write(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(link.conn.mav))
        if i % 20 == 19:
            time.sleep(0.005)  # a burst of hundreds would overflow the socket's buffer


def test_both_impairs_what_one_end_receives_as_well_as_what_it_sends():
    vehicle, gcs = _pair(parse_impairment("loss=30%,both,seed=4"))
    try:
        _beat(gcs, 200)
        up = _drain(vehicle, 0.5)
        _beat(vehicle, 200)
        down = _drain(gcs, 0.5)
        assert 110 < up < 170 and 110 < down < 170  # 140 expected each way
        assert gcs.inbound is not None and 50 < gcs.inbound.sender.lost <= 200 - down
    finally:
        gcs.close()
        vehicle.close()


def test_what_comes_in_is_delayed_too():
    vehicle, gcs = _pair(parse_impairment("delay=150ms,both"))
    try:
        _beat(gcs)
        assert _drain(vehicle, 0.05) == 0 and _drain(vehicle, 0.3) == 1  # what it sends
        _beat(vehicle)
        assert _drain(gcs, 0.05) == 0 and _drain(gcs, 0.3) == 1  # what it receives
    finally:
        gcs.close()
        vehicle.close()


@pytest.mark.parametrize("url", ["tcp:127.0.0.1:1", "udpin:127.0.0.1:0"])
def test_both_is_for_the_ground_stations_end_of_udpout_or_serial(url):
    with pytest.raises(LinkError, match="needs a udpout or serial link"):
        Link(url, 255, 190, None, parse_impairment("loss=1%,both"))


def test_an_error_reading_the_connection_reaches_the_links_owner():
    def unplugged() -> bytes:
        raise OSError("device reports readiness to read but returned no data")

    r, w = socket.socketpair()
    w.send(b"x")  # readable, so that the pump reads and fails
    inbound = ImpairedReceiver(unplugged, r.fileno, parse_impairment("loss=1%"))
    try:
        assert select.select([inbound.fileno()], [], [], 1.0)[0]  # woken
        with pytest.raises(OSError, match="returned no data"):
            inbound.recv()
    finally:
        inbound.close()
        r.close()
        w.close()
