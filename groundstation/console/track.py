"""The recorded track for the plots: a bounded ring of rows t, x, y, z, ref x, ref y, ref z
(world ENU; the reference NaN when none), numbered from the first so that a reader can ask
for the rows it has not seen. The operator records one; the screen keeps its own copy,
fed with the new rows of each frame."""

from __future__ import annotations

import threading

import numpy as np

__all__ = ["COLUMNS", "TRACK_KEPT", "Track"]

COLUMNS = 7
TRACK_KEPT = 3000
"""Rows kept (at 20 Hz: two and a half minutes)."""


class Track:
    """The last `kept` rows; thread-safe."""

    def __init__(self, kept: int = TRACK_KEPT) -> None:
        self._rows = np.full((kept, COLUMNS), np.nan)
        self.count = 0
        """Rows recorded so far (the ring holds the last `kept`)."""
        self._lock = threading.Lock()

    @property
    def kept(self) -> int:
        """How many rows the ring holds at most."""
        return len(self._rows)

    def append(self, row: np.ndarray) -> None:
        """Record one row."""
        with self._lock:
            self._rows[self.count % self.kept] = row
            self.count += 1

    def extend(self, rows: np.ndarray, count: int) -> None:
        """Take the newest rows of another track whose count is now `count`."""
        with self._lock:
            rows = rows[-self.kept :]
            for k, row in enumerate(rows, start=count - len(rows)):
                self._rows[k % self.kept] = row
            self.count = count

    def since(self, count: int) -> np.ndarray:
        """The rows recorded after the first `count` that are still kept, oldest first."""
        with self._lock:
            first = max(count, self.count - self.kept, 0)
            index = np.arange(first, self.count) % self.kept
            return self._rows[index].copy()

    def rows(self) -> np.ndarray:
        """Every row kept, oldest first."""
        return self.since(0)
