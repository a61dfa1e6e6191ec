"""The links' own defences: a udpin link (the vehicle's side) sends only to addresses that
sent it valid MAVLink (validly signed, with signing on), not to one that sent garbage.

That a datagram did not go somewhere is shown by what comes first: the link sends one
message, then the address is made a peer and the link sends another; from one socket to
another on loopback datagrams keep their order, so if the first had gone there it would be
the first to arrive."""

import select
import socket
from typing import Any

from common.mavlink.dialect import mavlink
from common.mavlink.links import DATAGRAM_MAX, Link
from common.mavlink.signing import sign

PATIENCE = 5.0
"""[s] The longest a datagram may take on loopback before a test fails."""
KEY = bytes(range(32))


def _heartbeat(sender: socket.socket, port: int, mav: Any = None) -> None:
    mav = mav or mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    msg = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    sender.sendto(msg.pack(mav), ("127.0.0.1", port))


def _read(link: Link) -> list[str]:
    """The types of the messages `link` reads once something has come."""
    assert select.select([link.fileno()], [], [], PATIENCE)[0], "nothing came to the link"
    return [m.get_type() for m in link.read()]


def _send(link: Link, custom_mode: int) -> bytes:
    """A heartbeat from the link, told apart from its others by `custom_mode`."""
    packet = mavlink.MAVLink_heartbeat_message(2, 12, 0, custom_mode, 4, 3).pack(link.conn.mav)
    link.write(packet)
    return packet


def _next(sock: socket.socket) -> bytes:
    """The next datagram `sock` receives."""
    sock.settimeout(PATIENCE)
    return sock.recv(4096)


def test_a_stray_datagram_does_not_make_a_udpin_link_send_there():
    link = Link("udpin:127.0.0.1:0", 1, 1)
    gcs, stray = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    try:
        for s in (gcs, stray):
            s.bind(("127.0.0.1", 0))
        port = link.local_port()
        _heartbeat(gcs, port)
        stray.sendto(b"\xfd\x09 not mavlink at all", ("127.0.0.1", port))
        assert _read(link) == ["HEARTBEAT"]
        assert link.bad_packets == 1
        first = _send(link, 1)
        assert _next(gcs) == first
        _heartbeat(stray, port)  # valid MAVLink from it: now it is a peer too
        assert _read(link) == ["HEARTBEAT"]
        second = _send(link, 2)
        assert _next(gcs) == second
        assert _next(stray) == second  # not the first: that never went there
    finally:
        link.close()
        gcs.close()
        stray.close()


def test_with_signing_an_unsigned_stranger_is_not_a_peer():
    link = Link("udpin:127.0.0.1:0", 1, 1, signing_key=KEY)
    stray = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        stray.bind(("127.0.0.1", 0))
        _heartbeat(stray, link.local_port())  # valid MAVLink, but not signed with the key
        assert _read(link) == [] and link.bad_packets == 1
        _send(link, 1)  # to the link's peers: none
        signed = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        sign(signed, KEY)
        _heartbeat(stray, link.local_port(), signed)  # signed with the key: a peer now
        assert _read(link) == ["HEARTBEAT"]
        second = _send(link, 2)
        assert _next(stray) == second  # not the first: that never went there
    finally:
        link.close()
        stray.close()


def _waiting(sock: socket.socket) -> list[bytes]:
    """The datagrams that come to `sock` within a moment."""
    out = []
    while select.select([sock], [], [], 0.2)[0]:
        out.append(sock.recv(65536))
    return out


def test_a_holding_link_sends_at_the_flush_alone_the_same_packets():
    """`hold` (the in-process vehicle's link) keeps a datagram's worth and more for the
    flush, which sends the same packets in the same order, whole in datagrams of at most
    DATAGRAM_MAX bytes, as a link that does not hold sends them."""
    for hold in (False, True):
        link = Link("udpin:127.0.0.1:0", 1, 1)
        gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            gcs.bind(("127.0.0.1", 0))
            _heartbeat(gcs, link.local_port())
            assert _read(link) == ["HEARTBEAT"]
            link.hold = hold
            packets = [
                mavlink.MAVLink_attitude_message(i, 0.1 * i, 0.2, 0.3, 0.0, 0.0, 0.0).pack(
                    link.conn.mav
                )
                for i in range(100)  # over 3,500 bytes: three datagrams' worth and more
            ]
            for p in packets:
                link.queue(p)
            early = _waiting(gcs)
            assert (early == []) == hold
            link.flush()
            got = early + _waiting(gcs)
            assert b"".join(got) == b"".join(packets)
            assert len(got) > 1
            assert all(len(d) <= DATAGRAM_MAX for d in got)
            assert all(d.startswith(b"\xfd") for d in got)  # each begins with a packet
        finally:
            link.close()
            gcs.close()
