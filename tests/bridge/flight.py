"""A flight through the bridge on the modelled serial line: an emulated vehicle, the
bridge, and the endpoint's commander on top, as a ground station talks to it."""

from __future__ import annotations

import math

from autopilot.endpoint import Px4Endpoint
from bridge.safety import BridgeSafety
from sim.params import SimParams
from tests.bridge.bridge_line import HOME, ModelledLine


class Flight:
    """An emulated vehicle, the bridge on a modelled line, and the endpoint's commander on
    top, ticked every serial cycle; STATUSTEXTs collected in `texts`."""

    def __init__(
        self,
        safety: BridgeSafety | None = None,
        params: SimParams | None = None,
        **config: object,
    ) -> None:
        self.line = ModelledLine(params=params, safety=safety, **config)
        self.backend = self.line.backend
        self.ep = Px4Endpoint(self.backend, [], origin=HOME)
        self.texts: list[str] = []
        self.ep.statustext = lambda severity, text: self.texts.append(text)  # type: ignore[method-assign]
        self.sent: list = []

    @property
    def commander(self):
        return self.ep.commander

    def run(self, seconds: float, until=None) -> bool:
        def tick(_: float) -> None:
            self.ep.tick()
            self.texts += [text for _, text in self.backend.take_notices()]  # as the server
            self.sent.append(self.backend.last_command)

        return self.line.run(seconds, until, each=tick)

    def height(self) -> float:
        return float(self.line.vehicle.truth().pos_W[2])

    def tilt_deg(self) -> float:
        r, p, _ = self.line.vehicle.estimate["euler"]
        return math.degrees(math.acos(math.cos(r) * math.cos(p)))

    def ready(self) -> None:
        assert self.run(10, lambda: self.ep.state.estimator_ok), "no estimate"

    def take_off(self, height: float = 2.5) -> None:
        self.ready()
        c = self.commander
        assert c.arm(self.ep.state).ok, self.texts
        assert self.run(3, lambda: self.ep.state.armed), "the motors did not start"
        assert c.takeoff(self.ep.state).ok
        assert self.run(15, lambda: self.height() > height - 0.2), "no climb"
        self.run(2)

    def close(self) -> None:
        self.line.close()
