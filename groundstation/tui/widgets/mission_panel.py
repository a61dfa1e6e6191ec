"""The mission panel: open a mission file (from `missions/` or any path), see its segments
and their checks, fly it (the app's `m`), and see each check's verdict when it ends."""

from __future__ import annotations

import math
from pathlib import Path

from rich.console import Group, RenderableType
from rich.table import Table
from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.widgets import Input, Label, OptionList, Static
from textual.widgets.option_list import Option

from groundstation.flight.result import FlightResult
from groundstation.mission.checks import UNITS, Checks
from groundstation.mission.schema import Mission, MissionError, load_mission

SHORT = {"tracking_error": "track", "tracking_error_3d": "track 3D", "steady_error": "steady"}
"""Check names as the segment table shows them (the others as they are)."""


def _limits(checks: Checks) -> str:
    parts = [
        f"{SHORT.get(name, name)} ≤ {limit:g} {UNITS[name]}"
        for name, limit in checks.limits().items()
    ]
    return ", ".join(parts) or "-"


def mission_view(mission: Mission, result: FlightResult | None) -> Group:
    """The mission's segments and checks, and the verdicts of its last flight."""
    head = Text()
    head.append(mission.name, style="bold")
    head.append(
        f"  {len(mission.segments)} segments, {mission.duration:.0f} s at "
        f"{mission.height:g} m; geofence {mission.safety.geofence_radius:g} m"
    )
    if mission.description:
        head.append(f"\n{mission.description}", style="dim")
    if mission.params:  # the operator must know that the flight changes the vehicle's gains
        said = ", ".join(f"{n} = {v:g}" for n, v in mission.params.items())
        head.append(f"\nsets for the flight, then restores: {said}", style="bold yellow")
    segs = Table(box=None, padding=(0, 1), show_edge=False)
    for col in ("#", "segment", "type", "s", "checks"):
        segs.add_column(col, justify="right" if col in ("#", "s") else "left")
    for seg in mission.segments:
        segs.add_row(
            str(seg.index + 1),
            seg.name,
            seg.kind,
            f"{seg.trajectory.duration:.0f}",
            _limits(seg.checks),
        )
    parts: list[RenderableType] = [head, segs]
    if result is not None:
        verdict = Text(f"\nlast flight: {result.outcome.value}", style="bold")
        if result.reason:
            verdict.append(f" ({result.reason})")
        parts.append(verdict)
        if result.checks:
            table = Table(box=None, padding=(0, 1), show_edge=False)
            for col in ("segment", "check", "limit", "measured", ""):
                table.add_column(col, justify="right" if col in ("limit", "measured") else "left")
            for c in result.checks:
                value = f"{c.value:.3f}{c.unit}" if math.isfinite(c.value) else "n/a"
                table.add_row(
                    c.segment,
                    c.check,
                    f"{c.limit:g}{c.unit}",
                    value,
                    Text("pass", style="green") if c.passed else Text("FAIL", style="bold red"),
                )
            parts.append(table)
            passed = sum(c.passed for c in result.checks)
            parts.append(
                Text(
                    f"{passed} of {len(result.checks)} checks passed",
                    style="bold" if passed == len(result.checks) else "bold red",
                )
            )
    return Group(*parts)


class MissionPanel(Horizontal):
    """File list and path on the left, the opened mission on the right."""

    def __init__(self, missions_dir: Path, *, id: str | None = None) -> None:
        super().__init__(id=id)
        self.missions_dir = missions_dir
        self.mission: Mission | None = None
        self._shown_result: FlightResult | None = None
        # held, not queried: a refresh while the app shuts down finds no children to query
        self._view = Static(
            "Open a mission: pick one (Enter) or type a path.\n"
            "m flies it (from the ground), x aborts it.",
            id="mission-view",
        )

    def compose(self) -> ComposeResult:
        files = sorted(self.missions_dir.glob("*.toml")) if self.missions_dir.is_dir() else []
        with Vertical(id="mission-files"):
            yield OptionList(*[Option(f.stem, id=str(f)) for f in files], id="mission-list")
            yield Input(placeholder="or a file's path, Enter", id="mission-path", compact=True)
            yield Label("", id="mission-error")
        with VerticalScroll(id="mission-detail"):
            yield self._view

    def open(self, path: str | Path) -> Mission | None:
        """Load a mission file; an invalid one shows its one-line error."""
        error = self.query_one("#mission-error", Label)
        try:
            mission = load_mission(path)
        except MissionError as exc:
            error.update(f"✗ {exc}")
            error.add_class("-error")
            return None
        error.update(f"opened {path}")
        error.remove_class("-error")
        self.mission = mission
        self._shown_result = None
        self.show(None)
        return mission

    def show(self, result: FlightResult | None) -> None:
        """Redraw the opened mission (with a flight's verdicts when given)."""
        if self.mission is not None:
            self._view.update(mission_view(self.mission, result))

    def show_result(self, result: FlightResult | None) -> None:
        """Show a flight's verdicts once (called at every refresh)."""
        if result is not None and result is not self._shown_result:
            self._shown_result = result
            self.show(result)

    def on_option_list_option_selected(self, event: OptionList.OptionSelected) -> None:
        event.stop()
        if event.option.id is not None:
            self.open(event.option.id)

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        if event.value.strip() and self.open(event.value.strip()) is not None:
            self.focus_list()  # opened: letters are flight keys again (m flies it)

    def focus_list(self) -> None:
        """Put the focus on the list of missions (arrows pick, Enter opens)."""
        self.query_one("#mission-list", OptionList).focus()
