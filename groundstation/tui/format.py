"""How numbers and states read on the console (shared by its widgets)."""

from __future__ import annotations

import math

from groundstation.link.telemetry import VehicleTelemetry


def num(value: float, fmt: str = "6.2f", missing: str = "-") -> str:
    """A number, or `missing` when it is not known (NaN)."""
    if value is None or not math.isfinite(value):
        return missing.rjust(len(format(0.0, fmt)))
    return format(value, fmt)


def clock(seconds: float) -> str:
    """mm:ss (or h:mm:ss)."""
    s = max(0, int(seconds))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


def mode_text(tel: VehicleTelemetry) -> str:
    """'AUTO.LOITER', 'OFFBOARD', or '?'."""
    return tel.mode.label if tel.mode is not None else "?"


GPS_FIX = {0: "no GPS", 1: "no fix", 2: "2D", 3: "3D", 4: "DGPS", 5: "RTK float", 6: "RTK"}
