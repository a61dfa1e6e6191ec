"""The trajectory form: pick hover, go-to, altitude step, rectangle or circle, edit its
fields, see the path before flying it. Every edit is validated at once: a value the
trajectory refuses marks its field and shows the reason under the form, and only a valid
form can be flown (the app's `s`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.message import Message
from textual.widgets import Input, Label, Select, Static

from groundstation.trajectories import TrajectoryError
from groundstation.trajectories.catalog import CATALOG, Choice, Field


@dataclass(frozen=True)
class Plan:
    """A valid form: what to fly, and its path (relative to home) for the preview."""

    choice: Choice
    values: dict[str, str]
    duration: float
    path: np.ndarray


Planner = Callable[[str, dict[str, str]], tuple[float, np.ndarray]]
"""(trajectory key, the form's values) -> (duration, path), or TrajectoryError."""


class TrajectoryForm(Vertical):
    """One set of fields per trajectory; the chosen one is shown."""

    class Changed(Message):
        """The form was edited: `plan` is None while it is invalid."""

        def __init__(self, plan: Plan | None) -> None:
            super().__init__()
            self.plan = plan

    def __init__(self, planner: Planner, *, id: str | None = None) -> None:
        """`planner(key, values)` returns (duration, path) or raises TrajectoryError (the
        operator's `plan_choice`, which knows where the vehicle is and the geofence)."""
        super().__init__(id=id)
        self.planner = planner
        self.choice = CATALOG[0]
        self.plan: Plan | None = None
        self.error: str = ""
        self._editors: dict[tuple[str, str], Select[str] | Input] = {}

    def compose(self) -> ComposeResult:
        yield Select(
            [(c.title, c.key) for c in CATALOG],
            value=self.choice.key,
            allow_blank=False,
            id="traj-kind",
            compact=True,
        )
        fields = VerticalScroll(id="traj-fields")
        fields.can_focus = False  # Tab goes from field to field, not to the scroller
        with fields:
            for choice in CATALOG:
                with Vertical(id=f"fields-{choice.key}", classes="field-set"):
                    yield Static(choice.description, classes="traj-about")
                    for f in choice.fields:
                        yield self._row(choice, f)
        yield Label("", id="traj-status")

    def _row(self, choice: Choice, f: Field) -> Horizontal:
        wid = f"{choice.key}-{f.name}"
        editor: Select[str] | Input
        if f.kind == "choice":
            editor = Select(
                [(o, o) for o in f.options],
                value=f.default,
                allow_blank=False,
                id=wid,
                compact=True,
                classes="traj-value",
            )
        else:
            editor = Input(
                f.default, id=wid, compact=True, classes="traj-value", select_on_focus=True
            )
        self._editors[choice.key, f.name] = editor
        return Horizontal(
            Label(f.label, classes="traj-label"),
            editor,
            Label(f.unit, classes="traj-unit"),
            classes="traj-row",
        )

    def on_mount(self) -> None:
        self._show(self.choice)

    def _show(self, choice: Choice) -> None:
        self.choice = choice
        for c in CATALOG:
            self.query_one(f"#fields-{c.key}").display = c is choice
        self.validate()

    def values(self) -> dict[str, str]:
        """The chosen trajectory's fields as typed."""
        out = {}
        for f in self.choice.fields:
            out[f.name] = str(self._editors[self.choice.key, f.name].value)
        return out

    def set_value(self, name: str, text: str) -> None:
        """Type `text` into a field of the chosen trajectory (validates)."""
        self._editors[self.choice.key, name].value = text

    def validate(self) -> Plan | None:
        """Check the form; mark the bad field and say why, or show the plan's summary."""
        values = self.values()
        bad = None
        try:
            duration, path = self.planner(self.choice.key, values)
        except TrajectoryError as exc:
            self.plan, self.error, bad = None, str(exc), exc.field
        else:
            self.plan = Plan(self.choice, values, duration, path)
            self.error = ""
        for f in self.choice.fields:
            self.query_one(f"#{self.choice.key}-{f.name}").set_class(f.name == bad, "-invalid")
        status = self.query_one("#traj-status", Label)
        status.set_class(self.plan is None, "-error")
        if self.plan is None:
            status.update(f"✗ {self.error}")
        else:
            length = float(np.sum(np.linalg.norm(np.diff(self.plan.path, axis=0), axis=1)))
            status.update(
                f"✓ {self.choice.title}: {self.plan.duration:.0f} s, "
                f"{length:.1f} m of path. s flies it"
            )
        self.post_message(self.Changed(self.plan))
        return self.plan

    def on_select_changed(self, event: Select.Changed) -> None:
        event.stop()
        if event.select.id == "traj-kind":
            choice = next(c for c in CATALOG if c.key == event.value)
            if choice is not self.choice:
                self._show(choice)
        else:
            self.validate()

    def on_input_changed(self, event: Input.Changed) -> None:
        event.stop()
        self.validate()
