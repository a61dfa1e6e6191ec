"""What an attacker on the network cannot do to a link: become a telemetry peer with an
unsigned RADIO_STATUS or the vehicle's own packets sent back, outnumber the peers, stay a
peer while silent, bind the vehicle's port too, reach a udpout link from elsewhere, replay a
signed packet on another link or after a restart, or lock out new streams with a timestamp
far ahead; and the keys a link refuses."""

from __future__ import annotations

import os
import select
import socket
from pathlib import Path

import pytest

from common.mavlink.dialect import mavlink
from common.mavlink.links import PEER_MAX, Link, LinkError
from common.mavlink.signing import (
    ReplayTable,
    SigningKeyError,
    read_key,
    sign,
    wall_ticks,
    write_key,
)

KEY = bytes(range(32))
PATIENCE = 2.0


def _socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(PATIENCE)
    return s


def _encoder(system: int = 255, key: bytes | None = None) -> mavlink.MAVLink:
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=190)
    if key is not None:
        sign(mav, key)
    return mav


def _heartbeat(mav: mavlink.MAVLink) -> bytes:
    return mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(mav)


def _read_all(link: Link) -> list:
    out = []
    while select.select([link.fileno()], [], [], 0.2)[0]:
        out += link.read()
    return out


def _gets(sock: socket.socket) -> bool:
    sock.settimeout(0.3)
    try:
        sock.recv(4096)
    except TimeoutError:
        return False
    return True


def test_with_signing_an_unsigned_radio_status_or_our_own_packet_makes_no_peer():
    link = Link("udpin:127.0.0.1:0", 1, 1, signing_key=KEY)
    gcs, stranger, echo = _socket(), _socket(), _socket()
    try:
        port = ("127.0.0.1", link.local_port())
        gcs.sendto(_heartbeat(_encoder(key=KEY)), port)
        radio = mavlink.MAVLink_radio_status_message(200, 190, 100, 90, 80, 0, 0)
        stranger.sendto(radio.pack(_encoder(system=51)), port)  # unsigned: allowed through
        echo.sendto(_heartbeat(_encoder(system=1, key=KEY)), port)  # the vehicle's own id
        kinds = [m.get_type() for m in _read_all(link)]
        assert kinds.count("HEARTBEAT") == 2 and "RADIO_STATUS" in kinds
        link.write(_heartbeat(link.conn.mav))
        assert _gets(gcs) and not _gets(stranger) and not _gets(echo)
    finally:
        link.close()
        for s in (gcs, stranger, echo):
            s.close()


def test_peers_are_capped_and_counted_and_a_silent_one_expires(monkeypatch):
    clock = [1000.0]
    monkeypatch.setattr("common.mavlink.links.time.monotonic", lambda: clock[0])
    link = Link("udpin:127.0.0.1:0", 1, 1)
    senders = [_socket() for _ in range(PEER_MAX + 3)]
    try:
        port = ("127.0.0.1", link.local_port())
        for s in senders:
            s.sendto(_heartbeat(_encoder()), port)
        _read_all(link)
        assert len(link.conn.clients) == PEER_MAX and link.peers_refused == 3
        clock[0] += 11.0  # PEER_IDLE: all quiet, but the last one speaks again
        senders[0].sendto(_heartbeat(_encoder()), port)
        _read_all(link)
        link.write(_heartbeat(link.conn.mav))
        assert link.conn.clients == {senders[0].getsockname()}
        assert _gets(senders[0]) and not _gets(senders[1])
    finally:
        link.close()
        for s in senders:
            s.close()


def test_a_udpin_port_cannot_be_shared():
    link = Link("udpin:127.0.0.1:0", 1, 1)
    port = link.local_port()
    try:
        with pytest.raises(LinkError, match="in use by another program"):
            Link(f"udpin:127.0.0.1:{port}", 1, 1)
        sneaky = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sneaky.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        with pytest.raises(OSError):
            sneaky.bind(("127.0.0.1", port))
        sneaky.close()
    finally:
        link.close()


def test_a_udpout_link_reads_only_its_destination():
    vehicle = _socket()
    link = Link(f"udpout:127.0.0.1:{vehicle.getsockname()[1]}", 255, 190)
    stranger = _socket()
    try:
        link.write(_heartbeat(link.conn.mav))  # the link's own port is now known
        _, here = vehicle.recvfrom(4096)
        stranger.sendto(_heartbeat(_encoder(system=7)), here)
        vehicle.sendto(_heartbeat(_encoder(system=1)), here)
        got = _read_all(link)
        assert [m.get_srcSystem() for m in got] == [1]
    finally:
        link.close()
        vehicle.close()
        stranger.close()


def _signed_arm() -> bytes:
    cmd = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    return cmd.pack(_encoder(key=KEY))


def test_a_signed_packet_taken_on_one_link_is_a_replay_on_another():
    table = ReplayTable()
    a = Link("udpin:127.0.0.1:0", 1, 1, signing_key=KEY, replays=table)
    b = Link("udpin:127.0.0.1:0", 1, 1, signing_key=KEY, replays=table)
    sender = _socket()
    try:
        arm = _signed_arm()
        sender.sendto(arm, ("127.0.0.1", a.local_port()))
        assert [m.get_type() for m in _read_all(a)] == ["COMMAND_LONG"]
        sender.sendto(arm, ("127.0.0.1", b.local_port()))
        assert _read_all(b) == [] and b.bad_packets == 1
    finally:
        a.close()
        b.close()
        sender.close()


def test_a_signed_packet_taken_before_a_restart_is_a_replay_after_it(tmp_path):
    arm = _signed_arm()
    for attempt in range(2):  # the vehicle, then the vehicle restarted
        table = ReplayTable.kept_for(KEY, 1, tmp_path)
        link = Link("udpin:127.0.0.1:0", 1, 1, signing_key=KEY, replays=table)
        sender = _socket()
        try:
            sender.sendto(arm, ("127.0.0.1", link.local_port()))
            assert len(_read_all(link)) == (1 if attempt == 0 else 0)
            table.save()
        finally:
            link.close()
            sender.close()
    assert not any(KEY.hex() in p.read_text() for p in Path(tmp_path).rglob("*.json"))


def _stamped(ticks: int) -> bytes:
    mav = _encoder(key=KEY)
    mav.signing.timestamp = ticks
    mav.signing.replay_table.outgoing = ticks
    msg = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    return msg.pack(mav)


def test_a_timestamp_far_ahead_is_refused_and_locks_nobody_out():
    table = ReplayTable()
    link = Link("udpin:127.0.0.1:0", 1, 1, signing_key=KEY, replays=table)
    sender = _socket()
    try:
        port = ("127.0.0.1", link.local_port())
        year = 365 * 24 * 3600 * 100_000
        sender.sendto(_stamped(wall_ticks() + year), port)
        assert _read_all(link) == []
        sender.sendto(_signed_arm(), port)  # a new stream, stamped now: taken
        assert [m.get_type() for m in _read_all(link)] == ["COMMAND_LONG"]
    finally:
        link.close()
        sender.close()


def test_a_key_others_can_read_or_a_trivial_key_is_refused(tmp_path):
    good = tmp_path / "good.key"
    write_key(good)
    assert len(read_key(good)) == 32
    os.chmod(good, 0o644)
    with pytest.raises(SigningKeyError, match="readable by others than its owner"):
        read_key(good)
    zeros = tmp_path / "zeros.key"
    zeros.write_text("00" * 32)
    os.chmod(zeros, 0o600)
    with pytest.raises(SigningKeyError, match="trivial key"):
        read_key(zeros)
