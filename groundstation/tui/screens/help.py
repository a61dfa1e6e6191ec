"""The help screen: every key binding of the console, and what the panels show."""

from __future__ import annotations

from rich.table import Table
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Static

NOTES = (
    "Setpoints go out at 50 Hz from a thread of their own; the screen redraws at 10 Hz.",
    "A trajectory starts from where the vehicle is; it enters OFFBOARD after its first "
    "setpoints. Hold and land switch mode first, then stop the setpoints.",
    "A lost link shows in red; the vehicle's failsafe acts on its own (hold, then land).",
    "Ctrl+K kills from anywhere, even while typing in a field.",
)


def bindings_table(bindings: list[Binding]) -> Table:
    """Key and description of each binding, in order, once per action."""
    table = Table(box=None, padding=(0, 2), show_edge=False, show_header=False)
    table.add_column(style="bold", justify="right")
    table.add_column()
    seen: dict[str, list[str]] = {}
    text: dict[str, str] = {}
    for b in bindings:
        seen.setdefault(b.action, []).append(b.key_display or b.key)
        text.setdefault(b.action, b.description)
    for action, keys in seen.items():
        table.add_row(" / ".join(keys), text[action])
    return table


class HelpScreen(ModalScreen[None]):
    """Lists the app's bindings; Esc, q or ? closes it."""

    BINDINGS = [Binding("escape,q,question_mark", "dismiss", "Close")]

    def __init__(self, bindings: list[Binding]) -> None:
        super().__init__()
        self.app_bindings = bindings

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="help-box"):
            yield Static("[b]Keys[/b]", classes="help-title")
            self.keys = bindings_table(self.app_bindings)
            yield Static(self.keys)
            yield Static("[b]Notes[/b]", classes="help-title")
            yield Static("\n".join(f"• {n}" for n in NOTES))
            yield Static("[dim]Esc, q or ? closes this screen. Ctrl+P: command palette.[/dim]")
