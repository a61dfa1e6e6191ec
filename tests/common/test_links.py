"""The links' own defences: a udpin link (the vehicle's side) sends only to addresses that
sent it valid MAVLink (validly signed, with signing on), not to one that sent garbage."""

import select
import socket

from common.mavlink.dialect import mavlink
from common.mavlink.links import Link


def _heartbeat(sender: socket.socket, port: int) -> None:
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    msg = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    sender.sendto(msg.pack(mav), ("127.0.0.1", port))


def _got(sock: socket.socket) -> bool:
    return bool(select.select([sock], [], [], 0.2)[0]) and bool(sock.recv(4096))


def test_a_stray_datagram_does_not_make_a_udpin_link_send_there():
    link = Link("udpin:127.0.0.1:0", 1, 1)
    gcs, stray = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    try:
        for s in (gcs, stray):
            s.bind(("127.0.0.1", 0))
        port = link.local_port()
        _heartbeat(gcs, port)
        stray.sendto(b"\xfd\x09 not mavlink at all", ("127.0.0.1", port))
        select.select([link.fileno()], [], [], 0.5)
        assert [m.get_type() for m in link.read()] == ["HEARTBEAT"]
        assert link.bad_packets == 1
        link.write(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(link.conn.mav))
        assert _got(gcs) and not _got(stray)
        _heartbeat(stray, port)  # valid MAVLink from it: now it is a peer too
        select.select([link.fileno()], [], [], 0.5)
        assert [m.get_type() for m in link.read()] == ["HEARTBEAT"]
        link.write(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(link.conn.mav))
        assert _got(gcs) and _got(stray)
    finally:
        link.close()
        gcs.close()
        stray.close()


def test_with_signing_an_unsigned_stranger_is_not_a_peer():
    link = Link("udpin:127.0.0.1:0", 1, 1, signing_key=bytes(range(32)))
    stray = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        stray.bind(("127.0.0.1", 0))
        _heartbeat(stray, link.local_port())  # valid MAVLink, but not signed with the key
        select.select([link.fileno()], [], [], 0.5)
        assert link.read() == [] and link.bad_packets == 1
        link.write(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(link.conn.mav))
        assert not _got(stray)
    finally:
        link.close()
        stray.close()
