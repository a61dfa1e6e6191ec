"""The compiled 1 kHz loop flies as its plain-Python reference does (the same kernels run
by CPython with NUMBA_DISABLE_JIT=1), within 1e-9 relative, for the same seed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sim.setpoint import local_setpoint
from sim.vehicle import SimVehicle

ROOT = Path(__file__).resolve().parents[2]

STEPS = 600
"""0.6 s: the reference runs at about 3 ms a step."""


def trajectory(model: str) -> np.ndarray:
    """Every 20 ms of two flights with wind and sensor noise: one airborne along a curve, one
    taking off from the ground; the true state, the estimate and the cascade's outputs."""
    rows = []
    airborne = SimVehicle(seed=11, model=model, position=(0, 0, 2.0), airborne=True, yaw=0.3)
    ground = SimVehicle(seed=12, model=model)
    ground.arm()
    for k in range(STEPS // 20):
        t = 0.02 * k
        airborne.set_setpoint(local_setpoint(pos=(np.sin(2 * t), t, 2.5), yaw=0.3 - t))
        ground.set_setpoint(local_setpoint(pos=(0.0, 0.0, 1.0), yaw=0.0))
        for v in (airborne, ground):
            v.step(20)
            e, c = v.est[0], v.ctrl[0]
            rows.append(np.concatenate([v.x, e["pos"], e["vel"], e["q"], c["u"], [c["thrust"]]]))
    return np.array(rows)


def reference(model: str, out: Path) -> np.ndarray:
    """`trajectory` flown with the kernels as plain Python, in a child process."""
    code = (
        "import sys, numpy; from tests.sim.test_reference import trajectory; "
        "numpy.save(sys.argv[2], trajectory(sys.argv[1]))"
    )
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    command = [sys.executable, "-c", code, model, str(out)]
    subprocess.run(command, env=env, cwd=ROOT, check=True, timeout=300)
    return np.load(out)


@pytest.mark.parametrize("model", ["full", "reduced"])
def test_the_compiled_loop_flies_as_the_plain_python_reference(model: str, tmp_path: Path):
    fast = trajectory(model)
    ref = reference(model, tmp_path / "ref.npy")
    assert fast.shape == ref.shape
    airborne, ground = fast[0::2], fast[1::2]  # the flights did something
    assert np.ptp(airborne[:, -4:-1], axis=0).min() > 0.01  # rate commands at work
    assert np.ptp(ground[:, -1]) > 0.5  # thrust [N] for the take-off
    if model == "full":  # (the reduced model has no true state in x)
        assert np.ptp(airborne[:, :2], axis=0).min() > 0.05  # off along its curve
    # relative to each quantity's own scale over the flight (an entry that passes through 0)
    scale = np.maximum(np.abs(ref).max(axis=0), 1e-6)
    worst = (np.abs(fast - ref) / scale).max()
    assert worst <= 1e-9, worst
