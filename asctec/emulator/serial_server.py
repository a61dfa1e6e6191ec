"""The emulated LLP on a serial line: a pseudo-terminal or a TCP port, paced at the baud.

The loop runs the vehicle in real time in 1 ms ticks and moves bytes no faster than the UART
would: 8N1 carries baud/10 bytes per second each way, so at 57600 baud a poll reply waits
its turn behind the previous one and the bandwidth budget of docs/asctec-protocol.md §1.9 is
real for the bridge in front of it. Pseudo-terminal: the path to open is `address`
(pyserial opens it at any baud; the pacing is here). TCP: one client at a time
(`socket://HOST:PORT` in pyserial).
"""

from __future__ import annotations

import contextlib
import logging
import os
import select
import socket
import threading
import time
import tty

from asctec.emulator.llp import EmulatedLlp
from asctec.protocol import HostStreamParser
from sim.clock import Pacer

__all__ = ["LlpSerialServer"]

log = logging.getLogger("hummingbird.llp")

TICK_MS = 1
UART_FIFO = 16
"""Bytes a UART's FIFO lets through at once (the token bucket's depth)."""


class _Bucket:
    """Bytes allowed so far at `rate` bytes per second, at most `depth` at once."""

    def __init__(self, rate: float, depth: int = UART_FIFO) -> None:
        self.rate, self.depth = rate, depth
        self.tokens = float(depth)
        self._last = time.monotonic()

    def take(self, wanted: int) -> int:
        now = time.monotonic()
        self.tokens = min(self.depth, self.tokens + (now - self._last) * self.rate)
        self._last = now
        n = min(wanted, int(self.tokens))
        self.tokens -= n
        return n


class LlpSerialServer:
    """Serves an `EmulatedLlp` on `where`: "pty", or "tcp:HOST:PORT" (port 0: any free)."""

    def __init__(self, llp: EmulatedLlp, where: str = "pty", baud: int = 57600) -> None:
        if baud <= 0:
            raise ValueError(f"baud must be positive, not {baud}")
        self.llp = llp
        self.baud = baud
        self.parser = HostStreamParser()
        self._stop = threading.Event()
        self._inbox = bytearray()
        self._outbox = bytearray()
        self.bytes_in = self.bytes_out = 0
        self._fd: int | None = None  # the pty master, or the TCP client
        self._client: socket.socket | None = None
        self._listen: socket.socket | None = None
        self._slave: int | None = None
        if where == "pty":
            master, slave = os.openpty()
            tty.setraw(slave)
            os.set_blocking(master, False)
            self._fd, self._slave = master, slave
            self.address = os.ttyname(slave)
        elif where.startswith("tcp:"):
            host, _, port = where[4:].rpartition(":")
            try:
                self._listen = socket.create_server((host or "127.0.0.1", int(port)))
            except (OSError, ValueError, OverflowError) as exc:  # (a port past 65535)
                raise ValueError(f"cannot listen on {where}: {exc}") from None
            self._listen.setblocking(False)
            h, p = self._listen.getsockname()[:2]
            self.address = f"socket://{h}:{p}"
        else:
            raise ValueError(f"serve the LLP on 'pty' or 'tcp:HOST:PORT', not {where!r}")

    def stop(self) -> None:
        """Ask the loop to end."""
        self._stop.set()

    def close(self) -> None:
        """Release the pty or the sockets."""
        for fd in (self._fd if self._client is None else None, self._slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        for s in (self._client, self._listen):
            if s is not None:
                s.close()
        self._fd = self._slave = self._client = self._listen = None

    # -- the loop -----------------------------------------------------------------------

    def run(self) -> None:
        """Serve until `stop()`, in real time."""
        rate = self.baud / 10.0
        rx, tx = _Bucket(rate), _Bucket(rate)
        pacer = Pacer(1.0)
        pacer.restart(self.llp.time)
        try:
            while not self._stop.is_set():
                due = pacer.wall_due(self.llp.time + TICK_MS * 1e-3)
                while True:  # bytes move as they arrive; the vehicle steps when due
                    remaining = due - time.monotonic()
                    self._io(max(0.0, remaining), rx, tx)
                    if remaining <= 0:
                        break
                if time.monotonic() - due > 0.2:  # we were stopped (a debugger, a VM)
                    pacer.restart(self.llp.time)
                self.llp.advance(TICK_MS)
        finally:
            self.close()

    def _io(self, timeout: float, rx: _Bucket, tx: _Bucket) -> None:
        """Read what arrived, handle what the UART has let through, send what it allows."""
        self._accept()
        fd = self._fd
        if fd is None:
            time.sleep(timeout)
            return
        with contextlib.suppress(OSError, ValueError):
            select.select([fd], [], [], timeout)
        try:
            data = os.read(fd, 4096) if self._client is None else self._client.recv(4096)
            if self._client is not None and data == b"":
                self._drop_client()
                return
            self._inbox += data
        except (BlockingIOError, InterruptedError):
            pass
        except OSError:
            if self._client is not None:
                self._drop_client()
                return
        n = rx.take(len(self._inbox))
        if n:
            chunk, self._inbox[:n] = bytes(self._inbox[:n]), b""
            self.bytes_in += n
            for cmd in self.parser.feed(chunk):
                self._outbox += self.llp.handle(cmd)
        n = tx.take(len(self._outbox))
        if n:
            try:
                sent = (
                    os.write(fd, self._outbox[:n])
                    if self._client is None
                    else self._client.send(self._outbox[:n])
                )
            except (BlockingIOError, InterruptedError):
                sent = 0
            except OSError:
                sent = len(self._outbox)  # nobody on the line: the bytes are lost
            self.bytes_out += sent
            del self._outbox[:sent]

    def _accept(self) -> None:
        if self._listen is None or self._client is not None:
            return
        try:
            client, peer = self._listen.accept()
        except BlockingIOError:
            return
        client.setblocking(False)
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._client, self._fd = client, client.fileno()
        log.info("LLP: %s connected", peer)

    def _drop_client(self) -> None:
        log.info("LLP: client gone")
        if self._client is not None:
            self._client.close()
        self._client = self._fd = None
        self._inbox.clear()
        self._outbox.clear()
