"""Seeded random streams, one per disturbance or sensor, drawn in fixed blocks.

Each stream has its own generator derived from the vehicle's seed and the stream's fixed
index, so switching one stream off (or adding a new one) leaves the others' sequences
unchanged, and draws are made in blocks of fixed size so that the numbers a step sees do not
depend on how the caller chunks the simulation: a seed gives bit-identical runs.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

STREAMS: dict[str, tuple[int, int]] = {
    "imu": (0, 6),  # gyro 3, accelerometer 3
    "baro": (1, 2),  # white noise, drift
    "mag": (2, 3),
    "gps": (3, 8),  # position 3, velocity 3, drift 2
    "wind": (4, 3),
}
"""Stream name -> (fixed index in the seed tree, normals per control step); the names are
`NoiseRows`' fields."""


class NoiseRows(NamedTuple):
    """The rows of standard normals one kernel call uses, an array of shape (vehicles, rows,
    width) per stream of `STREAMS`, by its name."""

    imu: np.ndarray
    baro: np.ndarray
    mag: np.ndarray
    gps: np.ndarray
    wind: np.ndarray


BLOCK = 1024
"""Rows drawn at a time."""


class NoiseStream:
    """Standard normal rows for one stream; all zeros when the stream is switched off."""

    def __init__(self, name: str, seed: int, enabled: bool) -> None:
        index, self.width = STREAMS[name]
        self.name = name
        self.enabled = bool(enabled)
        seq = np.random.SeedSequence(int(seed), spawn_key=(index,))
        self._rng = np.random.Generator(np.random.PCG64(seq))
        self._buf = np.zeros((0, self.width))
        self._pos = 0
        self._zeros = np.zeros((BLOCK, self.width))

    def initial(self, count: int) -> np.ndarray:
        """`count` one-off draws (turn-on biases) taken before any per-step row."""
        if not self.enabled:
            return np.zeros(count)
        return self._rng.standard_normal(count)

    def take(self, n: int) -> np.ndarray:
        """The next `n` rows, shape (n, width)."""
        if not self.enabled:
            if n > len(self._zeros):
                self._zeros = np.zeros((n, self.width))
            return self._zeros[:n]
        if self._pos + n > len(self._buf):
            rest = self._buf[self._pos :]
            blocks = [rest]
            have = len(rest)
            while have < n:
                blocks.append(self._rng.standard_normal((BLOCK, self.width)))
                have += BLOCK
            self._buf = np.concatenate(blocks)
            self._pos = 0
        rows = self._buf[self._pos : self._pos + n]
        self._pos += n
        return rows

    def take_into(self, out: np.ndarray) -> None:
        """The next len(out) rows written into `out` (shape (n, width), C-contiguous): the
        rows `take` would give, with no copy kept when they start a block."""
        if self.enabled and self._pos == len(self._buf) and len(out) == BLOCK:
            self._rng.standard_normal(out=out)
        else:
            out[:] = self.take(len(out))
