"""The status bar at the narrowest supported terminal: each of its two rows is cut at the
edge, so that what the vehicle flies (row 1) never pushes GPS, battery and the stream (row 2)
out of the bar."""

from __future__ import annotations

from pathlib import Path

import pytest
from textual.app import App, ComposeResult
from textual.geometry import Region

from common.mavlink.dialect import LandedState
from common.mavlink.px4 import Px4Mode
from groundstation.console.api import OperatorState
from groundstation.link.telemetry import VehicleTelemetry
from groundstation.link.vehicle_link import LinkState, LinkStatus
from groundstation.mission.runner import Phase
from groundstation.tui.widgets.status_bar import StatusBar

CSS = Path(__file__).resolve().parents[2] / "groundstation" / "tui" / "app.tcss"


class _Bar(App):
    CSS_PATH = str(CSS)

    def compose(self) -> ComposeResult:
        self.bar = StatusBar(id="status")
        yield self.bar


@pytest.mark.parametrize(("typing", "mission"), [(False, "rectangle"), (True, None)])
async def test_the_second_row_stays_at_80_columns(typing, mission):
    tel = VehicleTelemetry()
    tel.armed, tel.mode, tel.landed = True, Px4Mode.OFFBOARD, LandedState.IN_AIR
    link = LinkStatus(LinkState.CONNECTED, (1, 1), 100, 0, 0.0, 12.3, 0.2, "udp")
    phase = Phase.FLYING if mission else None
    st = OperatorState(
        True, link, tel, None, None, True, None, False, 10.0, 10.0, mission, phase, None
    )
    app = _Bar()
    async with app.run_test(size=(80, 24)) as pilot:
        app.bar.show(st, typing=typing)
        await pilot.pause()
        rows = [strip.text for strip in app.bar.render_lines(Region(0, 0, 80, 2))]
    assert "ARMED" in rows[0] and "in air" in rows[0]
    assert rows[1].startswith(" GPS") and "BAT" in rows[1] and "T+00:10" in rows[1]
    if mission:
        assert "MISSION rectangle" in rows[0]
