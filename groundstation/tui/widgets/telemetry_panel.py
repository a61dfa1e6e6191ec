"""Live telemetry next to the setpoint: position, velocity, attitude, and the errors."""

from __future__ import annotations

import math

import numpy as np
from rich.table import Table
from rich.text import Text
from textual.widgets import Static

from groundstation.console.api import OperatorState
from groundstation.tui.format import num


class TelemetryPanel(Static):
    """A small table, world ENU relative to home (x east, y north, z up). Labels are
    Text, not markup: "[m]" is a unit, not a style."""

    def show(self, st: OperatorState) -> None:
        """Draw a state."""
        tel = st.telemetry
        table = Table(box=None, padding=(0, 1), show_edge=False, expand=False)
        for col in ("", "now", "setpoint", "error"):
            table.add_column(col, justify="right")
        ref = st.reference
        home = st.home
        pos = tel.pos_enu - home
        sp = ref.pos - home if ref is not None else np.full(3, math.nan)
        for i, axis in enumerate("xyz"):
            table.add_row(Text(f"{axis} [m]"), num(pos[i]), num(sp[i]), num(pos[i] - sp[i]))
        spv = ref.vel if ref is not None else np.full(3, math.nan)
        for i, axis in enumerate("xyz"):
            table.add_row(
                Text(f"v{axis} [m/s]"),
                num(tel.vel_enu[i]),
                num(spv[i]),
                num(tel.vel_enu[i] - spv[i]),
            )
        for name, value in zip(("roll", "pitch", "yaw"), tel.euler_enu, strict=True):
            table.add_row(Text(f"{name} [deg]"), num(math.degrees(value), "6.1f"), "", "")
        horizontal = math.hypot(pos[0] - sp[0], pos[1] - sp[1])
        table.add_row(Text("track [m]"), num(horizontal), "", "")
        self.update(table)
