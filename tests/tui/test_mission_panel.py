"""The mission panel's view of a mission file: its segments, checks and what it sets."""

from pathlib import Path

from rich.console import Console

from groundstation.mission.schema import load_mission
from groundstation.tui.widgets.mission_panel import mission_view

ROOT = Path(__file__).resolve().parents[2]


def rendered(name: str) -> str:
    console = Console(width=120, record=True, color_system=None)
    console.print(mission_view(load_mission(ROOT / "missions" / name), None))
    return console.export_text()


def test_a_mission_that_sets_parameters_says_so_with_its_3d_checks():
    text = rendered("rectangle_fast.toml")
    assert "sets for the flight, then restores: HB_POS_TI = 10000" in text
    assert "track 3D ≤ 0.5 m" in text


def test_a_mission_without_parameters_says_nothing_of_them():
    text = rendered("rectangle.toml")
    assert "sets for the flight" not in text and "track ≤ 0.5 m" in text
