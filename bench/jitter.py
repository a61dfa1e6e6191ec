"""What the real-time jitter benchmarks share: a simulated vehicle in its own process, a CPU
hog pinned to the last core, this process's CPU time, and the streamer's timing report."""

from __future__ import annotations

import os
import resource
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np

HOG = "import os\nos.sched_setaffinity(0, {%d})\nwhile True: pass\n"


def free_port() -> int:
    """A UDP port nobody uses now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def cpu_seconds(pid: int | None = None) -> float:
    """User and system CPU time of this process (or of `pid`, from /proc) so far."""
    if pid is None:
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def start_vehicle(port: int) -> subprocess.Popen:
    """`groundstation sim` in real time, listening on a loopback port."""
    return subprocess.Popen(
        [sys.executable, "-m", "groundstation", "sim", "--mavlink", f"udpin:127.0.0.1:{port}"],
        stdout=subprocess.DEVNULL,
    )


def start_hog() -> subprocess.Popen | None:
    """A busy loop on the last core (None on a single core)."""
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < 2:
        return None
    return subprocess.Popen([sys.executable, "-c", HOG % cores[-1]])


def report(
    lateness: np.ndarray,
    rate: float,
    seconds: float,
    skipped: int,
    cpu: dict[str, float],
    hog: bool,
) -> None:
    """Print the count, interval error, lateness, drift and CPU figures of a run."""
    intervals = np.abs(np.diff(lateness)) * 1e3
    late = int(np.sum(lateness > 1e-3))
    print(
        f"{len(lateness)} setpoints in {seconds:g} s at {rate:g} Hz "
        f"(expected {int(seconds * rate)} +-1), {late} late > 1 ms, {skipped} skipped"
        f"{'' if hog else ', no CPU hog'}"
    )
    print(
        f"interval error: p50 {np.percentile(intervals, 50):.3f} ms, "
        f"p99 {np.percentile(intervals, 99):.3f} ms, max {intervals.max():.3f} ms"
    )
    print(
        f"lateness:       p50 {np.percentile(lateness, 50) * 1e3:.3f} ms, "
        f"p99 {np.percentile(lateness, 99) * 1e3:.3f} ms, max {lateness.max() * 1e3:.3f} ms"
    )
    print(
        f"drift: {lateness[-1] * 1e3:.3f} ms; CPU: "
        + ", ".join(f"{what} {100 * c / seconds:.1f} %" for what, c in cpu.items())
        + " of one core"
    )
