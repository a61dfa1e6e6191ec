"""A yes/no question that must be answered before something irreversible (starting the
motors, a kill, quitting while armed), and the console's three questions. `y` (or the
action's own key pressed again) confirms; Esc or `n` cancels."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Label


class ConfirmScreen(ModalScreen[bool | str]):
    """Dismisses with True (confirmed), False, or the name of an app action to run instead
    (`instead`: key -> action, e.g. land instead of a kill: one key, not n and then l)."""

    BINDINGS = [
        Binding("y", "answer(True)", "Yes"),
        Binding("n", "answer(False)", "No"),
        Binding("escape", "answer(False)", "Cancel"),
    ]

    def __init__(
        self,
        question: str,
        detail: str = "",
        also_yes: str | None = None,
        danger: bool = False,
        instead: dict[str, str] | None = None,
    ) -> None:
        super().__init__()
        self.question = question
        self.detail = detail
        if also_yes:
            self._bindings.bind(also_yes, "answer(True)", "Yes", show=False)
        for key, action in (instead or {}).items():
            self._bindings.bind(key, f"instead('{action}')", action, show=False)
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

    def action_instead(self, action: str) -> None:
        """Close, asking for `action` instead."""
        self.dismiss(action)


def motors_start(question: str, key: str) -> ConfirmScreen:
    """Before an action that would start the motors of a disarmed vehicle (`key` again, or
    y: yes): a stray key must not spin the props."""
    return ConfirmScreen(question, f"The motors start: props clear? {key} or y: yes.", also_yes=key)


def kill() -> ConfirmScreen:
    """Before a kill (k again, or y); h, l or r hold, land or return instead."""
    return ConfirmScreen(
        "KILL the motors now?",
        "The vehicle falls wherever it is. k or y: kill. h, l, r: hold, land, return instead.",
        also_yes="k",
        danger=True,
        instead={"h": "hold", "l": "land", "r": "return"},
    )


def quit_armed() -> ConfirmScreen:
    """Before quitting while the vehicle is armed or in the air."""
    return ConfirmScreen(
        "The vehicle is ARMED or in the air. Quit anyway?",
        "Setpoints stop: the vehicle's failsafe holds, then lands.",
        danger=True,
    )
