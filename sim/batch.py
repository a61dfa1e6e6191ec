"""Many simulated Hummingbirds stepped together: one state array per kind, N rows.

`VehicleBatch(vehicles)` stacks N `SimVehicle`s (each with its own parameters, wind and
seed, set up by `SimVehicle` itself) into one `sim.step.StepArrays` of N rows (the physics'
in tiles of `LANES` vehicles), and `step(n)` advances all of them by n control steps in one
compiled call, the tiles spread over the cores. Each tile is stepped by the single
vehicle's kernel, `sim.step.run_steps`, so the model, the controllers and the noise are
those of `SimVehicle`, which is a batch of one (one source of truth; tests/sim/test_batch.py
checks a batch against the same vehicles run one by one, bit for bit).
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from sim.dynamics.integrate import LANES, TILE_ROWS
from sim.dynamics.rigid_body import NX
from sim.jit import parallel_kernel
from sim.setpoint import SETPOINT_DTYPE, setpoint_bytes
from sim.step import StepArrays, run_steps
from sim.vehicle import DT, SimVehicle

__all__ = ["VehicleBatch"]

PER_THREAD = 16
"""Vehicles per thread at least: a thread's share must outweigh waking it (tens of µs)."""


@parallel_kernel
def run_batch(
    n: int,
    k0: int,
    dt: float,
    reduced: bool,
    arrays: tuple[np.ndarray, ...],
) -> int:
    """`run_steps` for every tile of the batch, with the same arguments."""
    for tile in numba.prange(StepArrays(*arrays).x.shape[0]):
        run_steps(n, k0, dt, reduced, arrays, tile)
    return k0 + n


class VehicleBatch:
    """N simulated vehicles in shared arrays, stepped together in lockstep (all the same
    model and step index).

    `vehicles`: new `SimVehicle`s, stacked in this order (their arrays are copied, the
    vehicles themselves are left as they were).
    `threads`: how many cores step them (default: all of numba's, one per `PER_THREAD`
    vehicles at least; the result does not depend on it).
    """

    def __init__(self, vehicles: Sequence[SimVehicle], threads: int | None = None) -> None:
        if not vehicles:
            raise ValueError("a batch needs at least one vehicle")
        first = vehicles[0]
        for v in vehicles:
            if (v.model, v.step_index) != (first.model, 0):
                raise ValueError("a batch's vehicles share a model, and are new")
        self.size = len(vehicles)
        most = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
        self.threads = min(most, threads or max(1, self.size // PER_THREAD))
        self.model = first.model
        self.step_index = 0

        tiles = -(-self.size // LANES)
        x = np.zeros((tiles * LANES, TILE_ROWS))  # a vehicle's rows, then its tile's layout
        for i, v in enumerate(vehicles):
            x[i] = v._rows
        rows = zip(*(v.arrays for v in vehicles), strict=True)
        arrays = {f: np.concatenate(row) for f, row in zip(StepArrays._fields, rows, strict=True)}
        arrays["x"] = np.ascontiguousarray(
            x.reshape(tiles, LANES, TILE_ROWS).transpose(0, 2, 1)
        ).reshape(tiles, TILE_ROWS * LANES)
        self.arrays = StepArrays(**arrays)
        """The kernel's arrays, a row per vehicle in the order given (and x a tile per row)."""
        a = self.arrays
        self.sensors, self.est, self.ctrl = (a.state[f] for f in ("sensors", "est", "ctrl"))
        self.setpoint = a.setpoint
        self._setpoint_rows = self.setpoint.view(np.float64).reshape(self.size, -1)
        self._setpoint_bytes = self.setpoint.data.cast("B")

    @property
    def x(self) -> np.ndarray:
        """The vehicles' true states, a row each (`sim.dynamics.rigid_body`'s layout; a copy)."""
        tiles = self.arrays.x.reshape(-1, TILE_ROWS, LANES)
        return tiles.transpose(0, 2, 1).reshape(-1, TILE_ROWS)[: self.size, :NX]

    @property
    def time(self) -> float:
        """Simulated time [s] since the vehicles were created."""
        return self.step_index * DT

    def set_setpoint(self, sp: np.ndarray) -> None:
        """One setpoint for every vehicle (a one-element record array), or one per vehicle."""
        # copied as float64 rows or as bytes: numpy's copy of records is five times as slow
        if len(sp) == 1:
            self._setpoint_rows[:] = np.frombuffer(setpoint_bytes(sp), np.float64)
        elif sp.dtype == SETPOINT_DTYPE and sp.shape == self.setpoint.shape:
            self._setpoint_bytes[:] = sp.tobytes()
        else:
            raise TypeError(f"expected one sim.setpoint record or {self.size}")

    def step(self, n: int = 1) -> None:
        """Advance every vehicle by `n` control steps (n ms)."""
        if n <= 0:
            return
        numba.set_num_threads(self.threads)
        numba.set_parallel_chunksize(1)
        reduced = self.model == "reduced"
        self.step_index = run_batch(n, self.step_index, DT, reduced, tuple(self.arrays))
