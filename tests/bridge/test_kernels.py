"""The bridge's compiled kernels are ready before it commands: in a fresh interpreter, a
flight through the bridge (take-off, position, attitude and body-rate setpoints, landing)
compiles nothing that `prepare_kernels` did not; an arm before it is refused; and the real
bridge on an empty kernel cache arms and holds with no release."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

from common.mavlink.dialect import mavlink, mavutil

ROOT = Path(__file__).resolve().parents[2]

FLIGHT = """
import logging, math, sys
logging.disable(logging.WARNING)
from numba.core.registry import CPUDispatcher
from bridge.kernels import prepare_kernels
from sim.params import SimParams
from sim.setpoint import attitude_setpoint, local_setpoint, rates_setpoint
from tests.bridge.flight import Flight

def compiled():
    # every kernel the bridge's modules call from Python, and how many types it has
    return {
        f"{name}.{k}": len(v.signatures)
        for name, mod in list(sys.modules.items())
        if name.startswith("bridge.")
        for k, v in vars(mod).items()
        if isinstance(v, CPUDispatcher)
    }

prepare_kernels(SimParams(), "ned")
f = Flight()
f.run(1.0)  # the emulated vehicle's own kernels, before the count
before = compiled()
f.take_off()
c = f.commander
for sp in (
    local_setpoint(pos=(2.0, 0.0, 2.5), yaw=0.0),
    attitude_setpoint((1.0, 0.0, 0.0, 0.0), 0.5),
    rates_setpoint((0.05, 0.0, 0.0), 0.5),
):
    for _ in range(20):
        c.offboard_input(sp, f.ep.state.time)
        f.run(0.05)
    c.set_mode(__import__("common.mavlink.px4", fromlist=["Px4Mode"]).Px4Mode.OFFBOARD, f.ep.state)
    f.run(1.0)
c.land(f.ep.state)
f.run(10)
after = compiled()
new = {k: (before.get(k, 0), n) for k, n in after.items() if n != before.get(k, 0)}
print(sorted(before), new)
sys.exit(1 if new or not before else 0)
"""


def test_a_flight_through_the_bridge_compiles_nothing_that_was_not_prepared():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    done = subprocess.run(
        [sys.executable, "-c", FLIGHT],
        check=False,
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr


def test_an_arm_before_the_kernels_are_ready_is_refused(monkeypatch, flights):
    f = flights()
    f.ready()
    monkeypatch.setattr("bridge.backend.kernels_ready", lambda: False)
    assert f.backend.arm_problem() == "the bridge's kernels are not compiled yet"


def _start(args: list[str], env: dict[str, str], log: Path) -> tuple[subprocess.Popen, str]:
    """A `groundstation` process and the first line it prints (its stderr into `log`)."""
    with log.open("w") as err:
        p = subprocess.Popen(
            [sys.executable, "-m", "groundstation", *args],
            stdout=subprocess.PIPE,
            stderr=err,
            text=True,
            env=env,
            cwd=ROOT,
        )
    assert p.stdout is not None
    return p, p.stdout.readline()


def test_the_bridge_on_an_empty_kernel_cache_arms_and_holds_with_no_release(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    llp, line = _start(["sim", "--asctec-serial", "pty", "--seed", "10"], env, tmp_path / "llp")
    pty = line.split(" on ")[1].split()[0]
    cold = dict(env, NUMBA_CACHE_DIR=str(tmp_path / "cache"))  # the first run after an install
    bridge, line = _start(
        [
            "bridge",
            "--serial",
            f"{pty}:57600",
            "--mavlink",
            f"udpin:127.0.0.1:{port}",
            "--unchecked",
        ],
        cold,
        tmp_path / "bridge",
    )
    try:
        assert "kernels ready in" in line, line
        c = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255)
        texts, armed_since = [], None

        def pump(seconds: float) -> None:
            nonlocal armed_since
            end = time.monotonic() + seconds
            beat = 0.0
            while time.monotonic() < end:
                if time.monotonic() - beat > 0.5:
                    c.mav.heartbeat_send(
                        mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0
                    )
                    beat = time.monotonic()
                m = c.recv_match(blocking=True, timeout=0.1)
                if m is None:
                    continue
                if m.get_type() == "STATUSTEXT":
                    texts.append(m.text)
                elif m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1:
                    armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                    armed_since = (armed_since or time.monotonic()) if armed else None

        end = time.monotonic() + 40  # the GPS fix, the estimate: then the arm is taken
        while time.monotonic() < end and armed_since is None:
            c.mav.command_long_send(
                1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
            )
            pump(1.0)
        pump(5.0)  # the motors idling on the ground, the cascade running every cycle
        assert armed_since is not None and time.monotonic() - armed_since > 4.0, texts
        assert not any("Released" in t for t in texts), [*texts, (tmp_path / "bridge").read_text()]
    finally:
        for p in (bridge, llp):
            p.terminate()
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
