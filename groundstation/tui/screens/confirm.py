"""A yes/no question that must be answered before something irreversible (kill, quitting
while armed). `y` (or the action's own key pressed again) confirms; Esc or `n` cancels."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Label


class ConfirmScreen(ModalScreen[bool]):
    """Dismisses with True (confirmed) or False."""

    BINDINGS = [
        Binding("y", "answer(True)", "Yes"),
        Binding("n", "answer(False)", "No"),
        Binding("escape", "answer(False)", "Cancel"),
    ]

    def __init__(
        self, question: str, detail: str = "", also_yes: str | None = None, danger: bool = False
    ) -> None:
        super().__init__()
        self.question = question
        self.detail = detail
        if also_yes:
            self._bindings.bind(also_yes, "answer(True)", "Yes", show=False)
        self.danger = danger

    def compose(self) -> ComposeResult:
        with Vertical(id="confirm-box", classes="danger" if self.danger else ""):
            yield Label(self.question, id="confirm-question")
            if self.detail:
                yield Label(self.detail, id="confirm-detail")
            yield Label("y: yes    n / Esc: no", id="confirm-keys")

    def action_answer(self, yes: bool) -> None:
        """Close with the answer."""
        self.dismiss(yes)
