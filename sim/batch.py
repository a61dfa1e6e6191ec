"""Many simulated Hummingbirds stepped together: one state array per kind, N rows.

`VehicleBatch(vehicles)` stacks N `SimVehicle`s (each with its own parameters, wind and
seed, set up by `SimVehicle` itself) into one `sim.step.StepArrays` of N rows, and `step(n)`
advances all of them by n control steps in one compiled call, the vehicles spread over the
cores. Each vehicle is stepped by the single vehicle's kernel, `sim.step.run_steps`, on its
own row, so the model, the controllers and the noise are those of `SimVehicle` (one source
of truth; tests/sim/test_batch.py checks a batch against the same vehicles run one by one,
bit for bit).

Noise: each vehicle keeps its own streams; the batch draws them a block (`BLOCK` steps) at a
time into (N, BLOCK, width) buffers, the same rows a single vehicle would take, and never
lets a call cross a block's end. The draws are shared among the batch's threads (numpy draws
without the GIL): drawn by one, they took a fifth of a large batch's time.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from functools import cache

import numba
import numpy as np

from sim.jit import parallel_kernel
from sim.noise import BLOCK, STREAMS, NoiseRows
from sim.setpoint import as_setpoint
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
    substeps: int,
    reduced: bool,
    arrays: tuple[np.ndarray, ...],
    noise: tuple[np.ndarray, ...],
    at: int,
) -> int:
    """`run_steps` for every vehicle (row) of the batch, with the same arguments."""
    for i in numba.prange(StepArrays(*arrays).x.shape[0]):
        run_steps(n, k0, dt, substeps, reduced, arrays, noise, at, i)
    return k0 + n


@cache
def _draw_pool(threads: int) -> ThreadPoolExecutor:
    """Threads that draw batches' noise, one pool per thread count for the process."""
    return ThreadPoolExecutor(threads, thread_name_prefix="batch-noise")


class VehicleBatch:
    """N simulated vehicles in shared arrays, stepped together in lockstep (all the same
    model, substeps and step index).

    `vehicles`: new `SimVehicle`s, stacked in this order (their arrays are copied, the
    vehicles themselves are left as they were, their noise streams taken over).
    `threads`: how many cores step them (default: all of numba's, one per `PER_THREAD`
    vehicles at least; the result does not depend on it).
    """

    def __init__(self, vehicles: Sequence[SimVehicle], threads: int | None = None) -> None:
        if not vehicles:
            raise ValueError("a batch needs at least one vehicle")
        first = vehicles[0]
        for v in vehicles:
            if (v.model, v.substeps, v.step_index) != (first.model, first.substeps, 0):
                raise ValueError("a batch's vehicles share a model and substeps, and are new")
        self.size = len(vehicles)
        most = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
        self.threads = min(most, threads or max(1, self.size // PER_THREAD))
        self.model = first.model
        self.substeps = first.substeps
        self.step_index = 0

        rows = zip(*(v.arrays for v in vehicles), strict=True)
        self.arrays = StepArrays._make(np.concatenate(row) for row in rows)
        """The kernel's arrays, a row per vehicle in the order given."""
        a = self.arrays
        self.x, self.sensors, self.est, self.ctrl = a.x, a.sensors, a.est, a.ctrl
        self.setpoint = a.setpoint
        names = NoiseRows._fields
        self._streams = [[v._streams[name] for v in vehicles] for name in names]
        self._noise = NoiseRows._make(
            np.zeros((self.size, BLOCK, STREAMS[name][1])) for name in names
        )
        self._at = BLOCK  # rows of the current block used: draw a block first

    @property
    def time(self) -> float:
        """Simulated time [s] since the vehicles were created."""
        return self.step_index * DT

    def set_setpoint(self, sp: np.ndarray) -> None:
        """One setpoint for every vehicle (a one-element record array), or one per vehicle."""
        rec = as_setpoint(sp) if len(sp) == 1 else sp
        self.setpoint[:] = rec

    def _draw(self) -> None:
        def draw(rows: range) -> None:
            for streams, buf in zip(self._streams, self._noise, strict=True):
                for i in rows:
                    streams[i].take_into(buf[i])

        shares = [range(k, self.size, self.threads) for k in range(self.threads)]
        if self.threads == 1:
            draw(shares[0])
        else:
            list(_draw_pool(self.threads).map(draw, shares))  # waits; re-raises an error
        self._at = 0

    def step(self, n: int = 1) -> None:
        """Advance every vehicle by `n` control steps (n ms)."""
        numba.set_num_threads(self.threads)
        while n > 0:
            if self._at == BLOCK:
                self._draw()
            m = min(n, BLOCK - self._at)
            reduced = self.model == "reduced"
            self.step_index = run_batch(
                m,
                self.step_index,
                DT,
                self.substeps,
                reduced,
                tuple(self.arrays),
                tuple(self._noise),
                self._at,
            )
            self._at += m
            n -= m
