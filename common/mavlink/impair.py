"""A bad radio, on purpose: what a link sends is lost, delayed, jittered, duplicated,
reordered or cut, seeded, so that a flight over it can be repeated.

    --impair loss=10%,delay=50ms,jitter=20ms,duplicate=1%,reorder=1%,cut=30s+2s,seed=7

Each write of a link (a datagram, or a stream's chunk) is one unit: lost with probability
`loss`, sent twice with `duplicate`, held back behind the next one with `reorder`, and sent
`delay` +- `jitter` (uniform) later, in order of its own due time; everything written during
`cut` (starting that long after the link opened, lasting the second figure) is lost. Times
are wall time: a vehicle in lockstep (`--speed max`) takes loss, duplicates and reordering,
not delays and cuts. The link's owner applies it to what it sends; both ends impaired make
both directions.
"""

from __future__ import annotations

import heapq
import logging
import random
import re
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

__all__ = ["ImpairedSender", "Impairment", "ImpairmentError", "parse_impairment"]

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


def parse_impairment(text: str) -> Impairment:
    """`loss=10%,delay=50ms,jitter=20ms,duplicate=1%,reorder=1%,cut=30s+2s,seed=7`, any
    of them, in any order."""
    fields: dict[str, float | int] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, sep, value = part.partition("=")
        if not sep or not value:
            raise ImpairmentError(f"{part!r}: expected KEY=VALUE, e.g. loss=10%")
        if key in fields or (key == "cut" and "cut_start" in fields):
            raise ImpairmentError(f"{key}: given twice")
        if key in ("loss", "duplicate", "reorder"):
            fields[key] = _fraction(key, value)
        elif key in ("delay", "jitter"):
            fields[key] = _seconds(key, value)
        elif key == "cut":
            start, plus, length = value.partition("+")
            if not plus:
                raise ImpairmentError(f"cut={value}: START+LENGTH, e.g. cut=30s+2s")
            fields["cut_start"] = _seconds("cut", start) if start != "0" else 0.0
            fields["cut_length"] = _seconds("cut", length)
        elif key == "seed":
            if not value.isdigit():
                raise ImpairmentError(f"seed={value}: a whole number")
            fields["seed"] = int(value)
        else:
            known = "loss, delay, jitter, duplicate, reorder, cut, seed"
            raise ImpairmentError(f"{key}: not an impairment (known: {known})")
    if not fields:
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
        """One unit (a datagram, a chunk of a stream) to impair and send."""
        imp, rnd = self.impairment, self._random
        now_out: list[bytes] = []
        with self._lock:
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
