"""Seeded random streams, one per disturbance or sensor, drawn inside the 1 kHz kernel.

Each stream is numpy's PCG64 generator, seeded from the vehicle's seed and the stream's fixed
index, so switching one stream off (or adding a new one) leaves the others' sequences
unchanged. Its state is a row of `RNG_WIDTH` uint64 that the kernel steps itself: `normal`
is numpy's `Generator.standard_normal` (the same PCG64 step, the same ziggurat and tables),
so a stream gives the numbers numpy's generator would, one row of `STREAMS`' width per
control step, whatever the chunking or the batching, with no Python per draw.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from llvmlite import ir  # type: ignore[import-untyped]
from numba import types
from numba.extending import intrinsic

# numpy's ziggurat tables for float64 normals, as numba's port of numpy's generators has them
from numba.np.random._constants import (
    fi_double,
    ki_double,
    wi_double,
    ziggurat_nor_inv_r,
    ziggurat_nor_r,
)

from sim.jit import Record, inline_kernel, kernel

STREAMS: dict[str, tuple[int, int]] = {
    "imu": (0, 6),  # gyro 3, accelerometer 3
    "baro": (1, 2),  # white noise, drift
    "mag": (2, 3),
    "gps": (3, 8),  # position 3, velocity 3, drift 2
    "wind": (4, 3),
}
"""Stream name -> (fixed index in the seed tree, normals per control step)."""
IMU, BARO, MAG, GPS, WIND = (STREAMS[name][0] for name in ("imu", "baro", "mag", "gps", "wind"))
"""Each stream's row in a vehicle's (len(STREAMS), RNG_WIDTH) array of generator states."""

STATE_HI, STATE_LO, INC_HI, INC_LO, ENABLED = range(5)
RNG_WIDTH = 5
"""A generator's row: PCG64's 128-bit state and increment as high and low halves, and 1 if
the stream is on (a stream that is off gives zeros)."""

NOISE_DTYPE = np.dtype(
    [
        ("state", np.uint64, (len(STREAMS), RNG_WIDTH)),  # each stream's generator, by row
        *((name, np.float64, (width,)) for name, (_, width) in STREAMS.items()),
    ],
    align=True,
)
"""A vehicle's noise: its streams' generators, and each stream's row of normals for this
step (a record, so that the kernel passes it on with no reference counting)."""

_MULTIPLIER = 0x2360ED051FC65DA44385DF649FCCF645  # PCG's default 128-bit LCG multiplier
_MASK64 = (1 << 64) - 1


class NoiseStream:
    """One stream's generator, before the kernel takes it over: one-off draws, then its state."""

    def __init__(self, name: str, seed: int, enabled: bool) -> None:
        index, self.width = STREAMS[name]
        self.name = name
        self.enabled = bool(enabled)
        seq = np.random.SeedSequence(int(seed), spawn_key=(index,))
        self._bits = np.random.PCG64(seq)

    def initial(self, count: int) -> np.ndarray:
        """`count` one-off draws (turn-on biases) taken before any per-step row."""
        if not self.enabled:
            return np.zeros(count)
        return np.random.Generator(self._bits).standard_normal(count)

    def kernel_state(self) -> np.ndarray:
        """The generator as it is now, as the kernel's row of `RNG_WIDTH` uint64."""
        pcg = self._bits.state["state"]
        state, inc = pcg["state"], pcg["inc"]
        return np.array(
            [state >> 64, state & _MASK64, inc >> 64, inc & _MASK64, int(self.enabled)],
            dtype=np.uint64,
        )


def _pcg64_step_ir(
    typingctx: Any, hi: types.Type, lo: types.Type, inc_hi: types.Type, inc_lo: types.Type
) -> tuple[Any, Callable[..., Any]]:
    """PCG64's step in 128-bit integers (state = state * multiplier + inc) and its XSL-RR
    output, (new high half, new low half, the 64 random bits), as numba's intrinsic."""
    u64 = types.uint64
    sig = types.UniTuple(u64, 3)(u64, u64, u64, u64)

    def codegen(context: Any, builder: ir.IRBuilder, signature: Any, args: list) -> Any:
        i64, i128 = ir.IntType(64), ir.IntType(128)
        shift = ir.Constant(i128, 64)

        def join(high: ir.Value, low: ir.Value) -> ir.Value:
            wide = builder.shl(builder.zext(high, i128), shift)
            return builder.or_(wide, builder.zext(low, i128))

        state = join(args[0], args[1])
        state = builder.add(builder.mul(state, ir.Constant(i128, _MULTIPLIER)), join(*args[2:]))
        high = builder.trunc(builder.lshr(state, shift), i64)
        low = builder.trunc(state, i64)
        rotate_type = ir.FunctionType(i64, [i64] * 3)
        rotate = builder.module.declare_intrinsic("llvm.fshr", [i64], rotate_type)
        mixed = builder.xor(high, low)
        bits = builder.call(rotate, [mixed, mixed, builder.lshr(high, ir.Constant(i64, 58))])
        return context.make_tuple(builder, signature.return_type, [high, low, bits])

    return sig, codegen


def _pcg64_step_python(
    hi: int, lo: int, inc_hi: int, inc_lo: int
) -> tuple[np.uint64, np.uint64, np.uint64]:
    """The same in Python integers, for the kernels run as plain Python (an intrinsic exists
    only compiled)."""
    state = (int(hi) << 64 | int(lo)) * _MULTIPLIER + (int(inc_hi) << 64 | int(inc_lo))
    high, low = state >> 64 & _MASK64, state & _MASK64
    mixed, rotate = high ^ low, high >> 58
    bits = (mixed >> rotate | mixed << (64 - rotate)) & _MASK64
    return np.uint64(high), np.uint64(low), np.uint64(bits)


_pcg64_step: Any = (
    _pcg64_step_python
    if numba.config.DISABLE_JIT  # type: ignore[attr-defined]
    else intrinsic(_pcg64_step_ir)
)


@inline_kernel
def _next_uint64(state: np.ndarray, stream: int) -> np.uint64:
    hi, lo, bits = _pcg64_step(
        state[stream, STATE_HI],
        state[stream, STATE_LO],
        state[stream, INC_HI],
        state[stream, INC_LO],
    )
    state[stream, STATE_HI] = hi
    state[stream, STATE_LO] = lo
    return bits


@inline_kernel
def _next_double(state: np.ndarray, stream: int) -> float:
    return (_next_uint64(state, stream) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@inline_kernel
def _candidate(state: np.ndarray, stream: int) -> tuple[np.uint64, np.uint64, float]:
    """The ziggurat's next candidate: its layer, its 52 random bits, and the normal it is."""
    r = _next_uint64(state, stream)
    idx = r & 0xFF
    r >>= 8
    rabs = (r >> 1) & 0x000FFFFFFFFFFFFF
    x = rabs * wi_double[idx]
    return idx, rabs, -x if r & 0x1 else x


@inline_kernel
def normal(state: np.ndarray, stream: int) -> float:
    """One standard normal from generator `state[stream]`: numpy's ziggurat
    (`random_standard_normal` in numpy's distributions.c) step for step, so the draws are
    numpy's to the bit."""
    idx, rabs, x = _candidate(state, stream)
    if rabs < ki_double[idx]:
        return x  # 99.3 % of the draws
    return _normal_rare(state, stream, idx, rabs, x)


@kernel
def _normal_rare(
    state: np.ndarray, stream: int, idx: np.uint64, rabs: np.uint64, x: float
) -> float:
    """The rest of `normal`, out of the draws' loops: the tail and the wedges."""
    while True:
        if idx == 0:  # the tail
            while True:
                xx = -ziggurat_nor_inv_r * math.log1p(-_next_double(state, stream))
                yy = -math.log1p(-_next_double(state, stream))
                if yy + yy > xx * xx:
                    if (rabs >> 8) & 0x1:
                        return -(ziggurat_nor_r + xx)
                    return ziggurat_nor_r + xx
        else:
            u = _next_double(state, stream)
            if (fi_double[idx - 1] - fi_double[idx]) * u + fi_double[idx] < math.exp(-0.5 * x * x):
                return x
        idx, rabs, x = _candidate(state, stream)
        if rabs < ki_double[idx]:
            return x


@kernel
def draw(n: Record) -> None:
    """Every stream's row for this step into noise record `n`: its next standard normals
    (zeros for a stream that is off)."""
    _draw(n.state, IMU, n.imu)
    _draw(n.state, BARO, n.baro)
    _draw(n.state, MAG, n.mag)
    _draw(n.state, GPS, n.gps)
    _draw(n.state, WIND, n.wind)


@inline_kernel
def _draw(state: np.ndarray, stream: int, out: np.ndarray) -> None:
    if state[stream, ENABLED] == 0:
        out[:] = 0.0
        return
    for k in range(out.shape[0]):
        out[k] = normal(state, stream)
