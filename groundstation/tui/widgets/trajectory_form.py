"""The trajectory form: pick hover, go-to, altitude step, rectangle or circle, edit its
fields, see the path before flying it. Every edit is planned at once, here (`catalog.plan`:
built from where the vehicle is and checked against the console's limits, no round trip to
the operator): a value the trajectory refuses marks its field and shows the reason under
the form, and only a valid plan can be flown (the app's `s` hands it to the operator). The
plan flown begins where the vehicle is: planned again when the vehicle has moved, as it is
flown (`current`) and while the form is shown (`follow`)."""

from __future__ import annotations

import math

import numpy as np
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.message import Message
from textual.widgets import Input, Label, Select, Static

from groundstation.flight.fence import Geofence
from groundstation.mission.settings import Safety
from groundstation.trajectories import TrajectoryError
from groundstation.trajectories.catalog import CATALOG, Choice, Field, Plan, plan

REPLAN = 0.1
"""[m] The vehicle moved this far from where the plan begins: plan again."""


class TrajectoryForm(Vertical):
    """One set of fields per trajectory; the chosen one is shown."""

    class Changed(Message):
        """The form was edited: `plan` is None while it is invalid."""

        def __init__(self, plan: Plan | None) -> None:
            super().__init__()
            self.plan = plan

    def __init__(self, *, id: str | None = None) -> None:
        super().__init__(id=id)
        safety = Safety()
        self.start: tuple[float, float, float] = (0.0, 0.0, 3.0)
        """Where a trajectory would begin (relative to home), as the operator last said."""
        self.fence: Geofence = safety.fence
        self.max_speed = safety.max_speed
        self.choice = CATALOG[0]
        self.plan: Plan | None = None
        self.error: str = ""
        self._editors: dict[tuple[str, str], Select[str] | Input] = {}
        # held, not queried: the app's 10 Hz redraw can plan again while the app shuts down
        # and the form's children are already gone
        self._sets: dict[str, Vertical] = {}
        self._status = Label("", id="traj-status")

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
                self._sets[choice.key] = Vertical(id=f"fields-{choice.key}", classes="field-set")
                with self._sets[choice.key]:
                    yield Static(choice.description, classes="traj-about")
                    for f in choice.fields:
                        yield self._row(choice, f)
        yield self._status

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
            self._sets[c.key].display = c is choice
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

    def follow(
        self, start: tuple[float, float, float], fence: Geofence, max_speed: float, shown: bool
    ) -> None:
        """Where a trajectory would begin and the limits, from the operator's state; while
        the form is `shown`, it plans again once the vehicle moved `REPLAN` from where its
        plan begins, or the limits changed (so that the preview is where it would fly)."""
        self.start, self.fence, self.max_speed = start, fence, max_speed
        if shown and self.is_mounted and self.stale():
            self.validate()

    def stale(self) -> bool:
        """The plan begins elsewhere than the vehicle now, or was checked with other limits."""
        p = self.plan
        return p is not None and (
            math.dist(p.start, self.start) > REPLAN
            or (p.fence, p.max_speed) != (self.fence, self.max_speed)
        )

    def current(self) -> Plan | None:
        """The plan to fly now: planned again first if it is stale."""
        return self.validate() if self.plan is None or self.stale() else self.plan

    def validate(self) -> Plan | None:
        """Plan the form; mark the bad field and say why, or show the plan's summary."""
        values = self.values()
        bad = None
        try:
            self.plan = plan(self.choice.key, values, self.start, self.fence, self.max_speed)
            self.error = ""
        except TrajectoryError as exc:
            self.plan, self.error, bad = None, str(exc), exc.field
        for f in self.choice.fields:
            self._editors[self.choice.key, f.name].set_class(f.name == bad, "-invalid")
        status = self._status
        status.set_class(self.plan is None, "-error")
        if self.plan is None:
            status.update(f"✗ {self.error}")
        else:
            length = float(np.sum(np.linalg.norm(np.diff(self.plan.path, axis=0), axis=1)))
            status.update(
                f"✓ {self.plan.title}: {self.plan.duration:.0f} s, "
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
