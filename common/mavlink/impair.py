"""A bad radio, on purpose: what a link sends is lost, delayed, jittered, duplicated,
reordered or cut, seeded, so that a flight over it can be repeated.

    --impair loss=10%,delay=50ms,jitter=20ms,duplicate=1%,reorder=1%,cut=30s+2s,seed=7[,both]

Each write of a link (a datagram, or a stream's chunk) is one unit: lost with probability
`loss`, sent twice with `duplicate`, held back behind the next one with `reorder`, and sent
`delay` +- `jitter` (uniform) later, in order of its own due time; everything written during
`cut` (starting that long after the link opened, lasting the second figure) is lost. Times
are wall time: a vehicle in lockstep (`--speed max`) takes loss, duplicates and reordering,
not delays and cuts. The link's owner applies it to what it sends; both ends impaired make
both directions. With `both`, one end impairs both directions itself: what it receives goes
through the same impairment (its own seed) before it is read, for a real vehicle whose end
is not ours (the ground station's udpout and serial links).
"""

from __future__ import annotations

import contextlib
import heapq
import logging
import random
import re
import select
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

__all__ = [
    "ImpairedReceiver",
    "ImpairedSender",
    "Impairment",
    "ImpairmentError",
    "parse_impairment",
]

log = logging.getLogger(__name__)


class ImpairmentError(ValueError):
    """An impairment that cannot be parsed; the message says which part and why."""


@dataclass(frozen=True)
class Impairment:
    """What a link suffers (probabilities 0-1, times in seconds)."""

    loss: float = 0.0
    delay: float = 0.0
    jitter: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    cut_start: float = 0.0
    cut_length: float = 0.0
    seed: int = 0
    both: bool = False  # this end impairs what it receives too

    @property
    def timed(self) -> bool:
        """Delays or a cut: it needs the wall clock (not a lockstep vehicle)."""
        return self.delay > 0 or self.jitter > 0 or self.cut_length > 0

    def reseeded(self, offset: int) -> Impairment:
        """The same impairment with another seed (the other end of an embedded link)."""
        return replace(self, seed=self.seed + offset)


_PERCENT = re.compile(r"^(\d+(?:\.\d+)?)%$")
_TIME = re.compile(r"^(\d+(?:\.\d+)?)(ms|s)$")


def _fraction(key: str, text: str) -> float:
    m = _PERCENT.match(text)
    if not m or float(m.group(1)) > 100:
        raise ImpairmentError(f"{key}={text}: a percentage from 0% to 100%, e.g. {key}=10%")
    return float(m.group(1)) / 100


def _seconds(key: str, text: str) -> float:
    m = _TIME.match(text)
    if not m:
        raise ImpairmentError(f"{key}={text}: a time such as 50ms or 2s")
    value = float(m.group(1)) * (0.001 if m.group(2) == "ms" else 1.0)
    if value > 60:
        raise ImpairmentError(f"{key}={text}: at most 60 s")
    return value


def _field(key: str, value: str) -> dict[str, float | int]:
    """The Impairment fields of one KEY=VALUE part."""
    if key in ("loss", "duplicate", "reorder"):
        return {key: _fraction(key, value)}
    if key in ("delay", "jitter"):
        return {key: _seconds(key, value)}
    if key == "cut":
        start, plus, length = value.partition("+")
        if not plus:
            raise ImpairmentError(f"cut={value}: START+LENGTH, e.g. cut=30s+2s")
        cut_start = _seconds("cut", start) if start != "0" else 0.0
        return {"cut_start": cut_start, "cut_length": _seconds("cut", length)}
    if key == "seed":
        if not value.isdigit():
            raise ImpairmentError(f"seed={value}: a whole number")
        return {"seed": int(value)}
    known = "loss, delay, jitter, duplicate, reorder, cut, seed, both"
    raise ImpairmentError(f"{key}: not an impairment (known: {known})")


def parse_impairment(text: str) -> Impairment:
    """`loss=10%,delay=50ms,jitter=20ms,duplicate=1%,reorder=1%,cut=30s+2s,seed=7`, any
    of them, in any order; `both` adds what this end receives."""
    fields: dict[str, float | int | bool] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, sep, value = part.partition("=")
        if part != "both" and (not sep or not value):
            raise ImpairmentError(f"{part!r}: expected KEY=VALUE, e.g. loss=10%")
        if key in fields or (key == "cut" and "cut_start" in fields):
            raise ImpairmentError(f"{key}: given twice")
        fields.update({"both": True} if part == "both" else _field(key, value))
    if not fields.keys() - {"both", "seed"}:
        raise ImpairmentError(f"{text!r}: no impairment given, e.g. loss=10%")
    if fields.get("jitter", 0.0) > fields.get("delay", 0.0):
        raise ImpairmentError("jitter: larger than the delay (a packet cannot arrive early)")
    return Impairment(**fields)  # type: ignore[arg-type]  # keys checked above


class ImpairedSender:
    """Sends through `write` what `impairment` lets through, when it lets it. `wall` is the
    monotonic clock (tests inject theirs). Counts what it did in `sent`, `lost`,
    `duplicated` and `reordered`."""

    def __init__(
        self,
        write: Callable[[bytes], None],
        impairment: Impairment,
        wall: Callable[[], float] = time.monotonic,
    ) -> None:
        self._write = write
        self.impairment = impairment
        self._wall = wall
        self._random = random.Random(impairment.seed)
        self._opened = wall()
        self._held: bytes | None = None
        self._due: list[tuple[float, int, bytes]] = []
        self._count = 0
        self.sent = self.lost = self.duplicated = self.reordered = 0
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._closed = False
        self._thread: threading.Thread | None = None
        if impairment.delay > 0:
            self._thread = threading.Thread(target=self._deliver, name="impaired link", daemon=True)
            self._thread.start()

    def send(self, data: bytes) -> None:
        """One unit (a datagram, a chunk of a stream) to impair and send (none once closed)."""
        imp, rnd = self.impairment, self._random
        now_out: list[bytes] = []
        with self._lock:
            if self._closed:
                return
            since = self._wall() - self._opened
            if imp.cut_start <= since < imp.cut_start + imp.cut_length:
                self.lost += 1 + (self._held is not None)  # the one held back too
                self._held = None
                return
            lost = rnd.random() < imp.loss
            units = [] if lost else [data] * (2 if rnd.random() < imp.duplicate else 1)
            self.lost += lost
            self.duplicated += max(0, len(units) - 1)
            if self._held is not None:  # the one held back goes after this one
                units.append(self._held)
                self._held = None
            elif units and rnd.random() < imp.reorder:
                self._held = units.pop()
                self.reordered += 1
            for unit in units:
                if imp.delay <= 0:
                    now_out.append(unit)
                    continue
                due = self._wall() + imp.delay + rnd.uniform(-imp.jitter, imp.jitter)
                self._count += 1
                heapq.heappush(self._due, (due, self._count, unit))
                self._wake.notify()
        for unit in now_out:
            self._out(unit)

    def _out(self, unit: bytes) -> None:
        """Write one unit, outside the lock; a writer's error loses that unit only."""
        try:
            self._write(unit)
        except Exception as exc:  # a link's write must not stop the delivery thread
            self.lost += 1
            log.warning("impaired link: a write failed (%s)", exc)
            return
        self.sent += 1

    def _deliver(self) -> None:
        while True:
            with self._lock:
                while not self._closed and (not self._due or self._due[0][0] > self._wall()):
                    wait = self._due[0][0] - self._wall() if self._due else 0.5
                    self._wake.wait(max(wait, 0.0))
                if self._closed:
                    return
                _, _, unit = heapq.heappop(self._due)
            self._out(unit)

    def close(self) -> None:
        """Stop delivering: what is still delayed or held back is lost, as on a radio
        switched off, and counted."""
        with self._lock:
            self._closed = True
            self.lost += len(self._due) + (self._held is not None)
            self._due.clear()
            self._held = None
            self._wake.notify()
        if self._thread is not None:
            self._thread.join(1.0)


class ImpairedReceiver:
    """What a link receives, through a bad radio: a thread reads the connection (`recv`,
    whenever the descriptor `fileno()` gives is readable) and hands each unit that
    `impairment` lets through, when it lets it, to a local socket pair. The link's owner
    waits on `fileno()` and reads `recv()` of this object instead of the connection's. An
    error reading the connection (a serial port unplugged) stops the thread and is raised
    by the next `recv()`, so that the owner reopens the link. A unit is one read: a
    datagram, or a serial port's chunk (so on serial the losses follow the reads' timing,
    not a fixed sequence)."""

    def __init__(
        self,
        recv: Callable[[], bytes | str],
        fileno: Callable[[], int],
        impairment: Impairment,
        wall: Callable[[], float] = time.monotonic,
    ) -> None:
        self._out, self._in = socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM)
        self._in.setblocking(False)
        self._out.setblocking(False)  # a reader that stops reading loses units, not threads
        self.sender = ImpairedSender(self._hand_over, impairment, wall)
        """What it did, in the sender's counts (`sent`, `lost`, ...)."""
        self._recv, self._fileno = recv, fileno
        self.error: Exception | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._pump, name="impaired link in", daemon=True)
        self._thread.start()

    def _pump(self) -> None:
        while not self._stop.is_set():
            try:
                if not select.select([self._fileno()], [], [], 0.1)[0]:
                    continue
                data = self._recv()
            except (OSError, ValueError) as exc:
                if not self._stop.is_set():
                    self.error = exc
                    with contextlib.suppress(OSError):
                        self._out.send(b"")  # wake the owner, whose recv() raises it
                return
            if data:
                self.sender.send(data.encode("latin-1") if isinstance(data, str) else data)

    def _hand_over(self, unit: bytes) -> None:
        self._out.send(unit)

    def fileno(self) -> int:
        """What to wait on for something to read."""
        return self._in.fileno()

    def recv(self) -> bytes:
        """One unit let through (b"" if none is waiting); raises the connection's error."""
        try:
            unit = self._in.recv(65536)
        except BlockingIOError:
            unit = b""
        if not unit and self.error is not None:
            raise OSError(f"reading the link: {self.error}") from self.error
        return unit

    def close(self) -> None:
        """Stop reading; what is still delayed is lost."""
        self._stop.set()
        self._thread.join(1.0)
        self.sender.close()
        self._out.close()
        self._in.close()
