"""`common.waker.Waker`: a wait on it ends the moment it is woken, and every wait after; the
ground station's link reader and a vehicle's host stop waiting at once when stopped."""

import select
import socket
import threading

from autopilot.host import EndpointHost
from common.waker import Waker
from groundstation.link.vehicle_link import VehicleLink
from tests.groundstation.link_fakes import PATIENCE, FakeWall

LONG_WAIT = 60.0
"""[s] Longer than any test may take: a wait that ends did so because it was woken."""


def test_a_wait_ends_when_woken_and_every_one_after():
    waker = Waker()
    try:
        assert select.select([waker.fileno()], [], [], 0)[0] == []
        waiting = threading.Thread(
            target=select.select, args=([waker.fileno()], [], [], LONG_WAIT), daemon=True
        )
        waiting.start()
        waker.wake()
        waiting.join(PATIENCE)
        assert not waiting.is_alive()
        assert select.select([waker.fileno()], [], [], 0)[0] == [waker.fileno()]  # for good
    finally:
        waker.close()
    waker.wake()  # closed: nothing to wake, no error


def test_closing_a_link_ends_its_readers_wait(monkeypatch):
    monkeypatch.setattr("groundstation.link.reader.SELECT_TIMEOUT", LONG_WAIT)
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(PATIENCE)
    link = VehicleLink(f"udpout:127.0.0.1:{rx.getsockname()[1]}", wall=FakeWall())
    try:
        rx.recv(4096)  # its first heartbeat: the reader waits from then on
    finally:
        link.close()  # waits 2 s at most for the reader
        rx.close()
    assert not link._thread.is_alive()


def test_stopping_a_host_ends_its_wait():
    host = EndpointHost(["udpin:127.0.0.1:0"], sysid=1)
    try:
        waiting = threading.Thread(target=host.wait, args=(LONG_WAIT,), daemon=True)
        waiting.start()
        host.stop()
        waiting.join(PATIENCE)
        assert not waiting.is_alive() and host.stopping
    finally:
        host.close()
