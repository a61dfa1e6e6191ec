"""The parameter dialog: a vehicle parameter's name and new value; shows the value the
vehicle has now as the name is typed. The vehicle checks the range and says no itself."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Input, Label


class ParamScreen(ModalScreen[tuple[str, float] | None]):
    """Dismisses with (name, value), or None when cancelled."""

    BINDINGS = [Binding("escape", "cancel", "Cancel")]

    def __init__(self, parameters: dict[str, float]) -> None:
        super().__init__()
        self.parameters = parameters

    def compose(self) -> ComposeResult:
        with Vertical(id="param-box"):
            yield Label("Set a vehicle parameter", classes="help-title")
            yield Input(placeholder="name, e.g. HB_XY_VEL_P", id="param-name")
            yield Input(placeholder="value", id="param-value")
            yield Label("", id="param-hint")
            yield Label("Enter: set    Esc: cancel", id="confirm-keys")

    def on_input_changed(self, event: Input.Changed) -> None:
        if event.input.id != "param-name":
            return
        name = event.value.strip().upper()
        hint = self.query_one("#param-hint", Label)
        if name in self.parameters:
            hint.update(f"{name} is {self.parameters[name]:g} now")
        else:
            close = [p for p in self.parameters if p.startswith(name)][:4] if name else []
            hint.update(
                ("no such parameter; " if name else "")
                + (f"known: {', '.join(close)}…" if close else "")
            )

    def on_input_submitted(self, event: Input.Submitted) -> None:
        if event.input.id == "param-name":
            self.query_one("#param-value", Input).focus()
            return
        name = self.query_one("#param-name", Input).value.strip().upper()
        text = self.query_one("#param-value", Input).value.strip()
        try:
            value = float(text)
        except ValueError:
            self.query_one("#param-hint", Label).update(f"✗ value must be a number, not {text!r}")
            return
        if not name:
            self.query_one("#param-hint", Label).update("✗ which parameter?")
            return
        self.dismiss((name, value))

    def action_cancel(self) -> None:
        """Close without setting anything."""
        self.dismiss(None)
