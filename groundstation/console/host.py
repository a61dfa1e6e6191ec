"""The console's operator in a process of its own, so that drawing never delays a setpoint.

In one process the terminal UI's rendering and plotting hold the GIL and compete with the
setpoint streamer for the CPU (measured with bench/tui_jitter.py: lateness p99 5 ms, and
full garbage collections of 90 ms). So `groundstation` with no subcommand runs the
`Operator` (link, streamer, driver, flight logs, and the embedded simulated vehicle) in a
child process, and the UI calls it through a proxy: each call is a round trip on a local
socket, and a `Refused` or `TrajectoryError` raised there is raised here, whole.

If the UI's process dies, the child sees its parent change and closes the operator:
setpoints stop and the vehicle's own failsafe holds, then lands.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import threading
import time
from multiprocessing.managers import BaseManager
from pathlib import Path
from typing import Any, cast

from groundstation.console.api import API, OperatorApi
from groundstation.console.operator import Operator

__all__ = ["RemoteOperator"]

EXPOSED = API
"""What the UI may call: every member of `OperatorApi`."""

_hosted: list[Operator] = []


def _host_operator(*args: Any, **kwargs: Any) -> Operator:
    op = Operator(*args, **kwargs)
    _hosted.append(op)
    return op


class _Host(BaseManager):
    pass


_Host.register("Operator", _host_operator, exposed=EXPOSED)


def _orphan_watch(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(0.5)
    logging.getLogger("hummingbird.operator").warning("the console is gone: closing")
    for op in _hosted:
        op.close()
    os._exit(0)


def _setup(log_file: str | None, parent: int) -> None:
    """In the child: Ctrl-C belongs to the UI, logs go to the file, orphans close."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if log_file:
        handler = logging.FileHandler(log_file, encoding="utf-8")
        handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s: %(message)s"))
        root = logging.getLogger()
        root.addHandler(handler)
        root.setLevel(logging.INFO)
    threading.Thread(target=_orphan_watch, args=(parent,), daemon=True).start()


class RemoteOperator:
    """An `Operator` (made with these arguments) in a child process: `api` calls it as if it
    were here; only the members of `OperatorApi` are exposed."""

    def __init__(self, *args: Any, log_file: Path | None = None, **kwargs: Any) -> None:
        self._host = _Host(ctx=multiprocessing.get_context("spawn"))
        self._host.start(_setup, (str(log_file) if log_file else None, os.getpid()))
        # BaseManager.register made `Operator` at run time; its proxy exposes the API
        proxy = self._host.Operator(*args, **kwargs)  # type: ignore[attr-defined]
        self.api = cast(OperatorApi, proxy)
        self.pid: int = self._host._process.pid  # type: ignore[attr-defined]
        """The operator's process."""

    def shutdown(self) -> None:
        """Close the operator and stop its process."""
        try:
            self.api.close()
        finally:
            self._host.shutdown()
