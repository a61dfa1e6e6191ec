"""Waiting for a message from the vehicle: a thread registers what it awaits (`expect`)
before sending what provokes it, the link's reader thread hands each message that comes in
to the waiters it matches (`answer`), and the thread blocks on its waiter (`wait`) with a
timeout of wall time, never a sleep.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from common.mavlink.dialect import Message

__all__ = ["Waiter", "Waiters"]


class Waiter:
    """One awaited message: what matches it, and the message once it came."""

    def __init__(self, match: Callable[[Message], bool]) -> None:
        self.match = match
        self.event = threading.Event()
        self.msg: Message | None = None


class Waiters:
    """The messages awaited on one link, safe from any thread."""

    def __init__(self) -> None:
        self._waiters: list[Waiter] = []
        self._lock = threading.Lock()

    def expect(self, match: Callable[[Message], bool]) -> Waiter:
        """Register interest in a message before sending what provokes it."""
        w = Waiter(match)
        with self._lock:
            self._waiters.append(w)
        return w

    def wait(self, waiter: Waiter, timeout: float) -> Message | None:
        """The awaited message, or None after `timeout` s of wall time."""
        if not waiter.event.wait(timeout):
            with self._lock:
                if waiter in self._waiters:
                    self._waiters.remove(waiter)
                    return None
            # else the reader answered it as the wait ended (it sets, then removes, locked)
        return waiter.msg

    def answer(self, msg: Message) -> None:
        """Give `msg` to every waiter it matches; each is answered once."""
        with self._lock:
            for w in list(self._waiters):
                if w.match(msg):
                    w.msg = msg
                    w.event.set()
                    self._waiters.remove(w)
