"""A wait on links that another thread can end at once.

A loop that waits on its links with `select` (the ground station's link reader, a vehicle's
host) adds a `Waker` to what it waits on; `wake()` from another thread makes the wait return
now, not at its timeout. It is for stopping, which is for good: what `wake()` sent is never
read, so every wait after it returns at once too.
"""

from __future__ import annotations

import contextlib
import socket

__all__ = ["Waker"]


class Waker:
    """A socket pair: wait on `fileno()`, `wake()` makes it readable, `close()` both ends."""

    def __init__(self) -> None:
        self._wait, self._wake = socket.socketpair()
        self._wake.setblocking(False)  # a full buffer is readable already: nothing to add

    def fileno(self) -> int:
        """What to wait on, with the links."""
        return self._wait.fileno()

    def wake(self) -> None:
        """End the wait under way, and every one after it."""
        # closed: nobody waits any more; full (BlockingIOError): the wait ends already
        with contextlib.suppress(OSError):
            self._wake.send(b"\0")

    def close(self) -> None:
        """Close both ends (`wake()` does nothing after)."""
        self._wait.close()
        self._wake.close()
