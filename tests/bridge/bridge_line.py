"""The bridge and the emulated LLP joined by a modelled serial line, in virtual time.

Bytes cross the line at baud/10 per second each way, in order, as on a UART; the LLP steps
at 1 kHz; the bridge polls and commands as its server loop does (poll at the cycle start,
command when the IMU reply is in or at `CONTROL_BY` of the cycle). Everything runs as fast
as the CPU allows and the same seed gives the same flight, so tests can fly through the
bridge without waiting for the wall clock.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from asctec.emulator.llp import EmulatedLlp, LlpConfig
from asctec.protocol import HostStreamParser
from bridge.backend import BridgeBackend
from bridge.kernels import prepare_kernels
from bridge.llp_link import LlpLink
from bridge.param_file import ParamFile
from bridge.safety import BridgeSafety
from bridge.schedule import PollSchedule
from bridge.server import CONTROL_BY
from sim.backend import SimBackend
from sim.params import SimParams
from sim.vehicle import SimVehicle

HOME = (31.0252, 121.4337, 5.0)


class _IdlePort:
    """A port nobody reads from: the line below delivers the bytes itself."""

    def __init__(self, line: ModelledLine) -> None:
        self.line = line

    def read(self, n: int) -> bytes:
        time.sleep(0.05)
        return b""

    def write(self, data: bytes) -> int:
        self.line.uplink += data
        return len(data)

    def cancel_read(self) -> None:
        pass

    def flush(self) -> None:
        pass

    def close(self) -> None:
        pass


class ModelledLine:
    """An emulated LLP and a bridge backend on a line of `baud`, stepped 1 ms at a time."""

    def __init__(
        self,
        baud: int = 57600,
        seed: int = 4,
        params: SimParams | None = None,
        safety: BridgeSafety | None = None,
        param_file: ParamFile | None = None,
        **config: object,
    ) -> None:
        """`config`: the emulated LLP's `LlpConfig`; `safety`: the bridge's (default: no
        props-off check needed)."""
        prepare_kernels(params or SimParams(), "ned")  # as the bridge's server does first
        self.now = 0.0
        self.vehicle = SimVehicle(params, seed=seed)
        self.llp = EmulatedLlp(SimBackend(self.vehicle), HOME, LlpConfig(**config))
        self.parser = HostStreamParser()
        self.uplink = bytearray()
        self.downlink = bytearray()
        self._budget = [0.0, 0.0]
        self.per_ms = baud / 10.0 / 1000.0
        self.link = LlpLink(_IdlePort(self), clock=lambda: self.now)
        self.backend = BridgeBackend(
            self.link,
            PollSchedule(baud),
            params or SimParams(),
            str(config.get("axes", "ned")),  # type: ignore[arg-type]
            str(config.get("gesture", "sdk")),  # type: ignore[arg-type]
            clock=lambda: self.now,
            safety=safety or BridgeSafety(unchecked=True),
            param_file=param_file,
        )
        self._period_ms = round(1000.0 / self.backend.schedule.rate)
        self._ms = 0
        self._commanded = True

    def attach(self, host: object, rate: float) -> None:
        """Put another host on the line (it has `poll()` and `control()`), cycling at `rate`."""
        self.backend = host  # type: ignore[assignment]
        self._period_ms = round(1000.0 / rate)

    def _move(self) -> None:
        for i, (queue, deliver) in enumerate(
            ((self.uplink, self._to_llp), (self.downlink, self.link.receive))
        ):
            self._budget[i] = min(self._budget[i] + self.per_ms, 16.0) if queue else 0.0
            n = min(len(queue), int(self._budget[i]))
            if n:
                chunk = bytes(queue[:n])
                del queue[:n]
                self._budget[i] -= n
                deliver(chunk)

    def _to_llp(self, chunk: bytes) -> None:
        for cmd in self.parser.feed(chunk):
            self.downlink += self.llp.handle(cmd)

    def step(self) -> None:
        """One millisecond: a cycle's poll or command if due, the line, the vehicle."""
        phase = self._ms % self._period_ms
        if phase == 0:
            self.backend.poll()
            self._commanded = False
        elif not self._commanded and (
            self.link.imu_fresh.is_set() or phase >= int(CONTROL_BY * self._period_ms)
        ):
            self.backend.control()
            self._commanded = True
        self._move()
        self.llp.advance(1)
        self._ms += 1
        self.now = self._ms * 1e-3

    def run(
        self,
        seconds: float,
        until: Callable[[], bool] | None = None,
        each: Callable[[float], None] | None = None,
    ) -> bool:
        """Step for `seconds` of virtual time, or until `until()`; `each(t)` every cycle."""
        for _ in range(round(seconds * 1000)):
            if self._ms % self._period_ms == 0:
                if until is not None and until():
                    return True
                if each is not None:
                    each(self.now)
            self.step()
        return until is None

    def truth_xy(self) -> np.ndarray:
        """The vehicle's true position."""
        return self.vehicle.truth().pos_W.copy()

    def close(self) -> None:
        """Stop the link's reader."""
        self.link.close()
