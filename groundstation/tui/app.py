"""The operator's console: a Textual app over an `Operator`.

Tabs: Flight (telemetry against the setpoint, and the live plots), Trajectory (the form and
its preview), Mission (open, fly, verdicts), Messages (the log). The status bar, the
lost-link banner, the last action's result and the footer's keys are always visible.

Every action runs in a worker thread (a command may wait for its ack) and ends in the
action line: done, or refused with the reason (which the operator has logged already). The
screen redraws ten times a second from one `OperatorApi.state()` snapshot, which brings
only the track rows and message lines it has not seen (it keeps its own copy of the track);
the setpoints are not the screen's business (their thread streams on its own, in the
operator's process: `groundstation.console.host`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

from textual.app import App, ComposeResult, SystemCommand
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.events import Resize
from textual.screen import Screen
from textual.widgets import Footer, Input, Label, Static, TabbedContent, TabPane, Tabs

from common.mavlink.dialect import LandedState, Severity
from groundstation.console.api import OperatorApi, OperatorState, Refused
from groundstation.console.message_log import LogKind
from groundstation.console.track import Track
from groundstation.link.vehicle_link import LinkState
from groundstation.tui.screens import confirm
from groundstation.tui.screens.confirm import ConfirmScreen
from groundstation.tui.screens.help import HelpScreen
from groundstation.tui.screens.param import ParamScreen
from groundstation.tui.widgets.event_log import EventLog
from groundstation.tui.widgets.mission_panel import MissionPanel
from groundstation.tui.widgets.plots import ErrorPlot, HeightPlot, TrackPlot
from groundstation.tui.widgets.status_bar import StatusBar
from groundstation.tui.widgets.telemetry_panel import TelemetryPanel
from groundstation.tui.widgets.trajectory_form import TrajectoryForm

__all__ = ["HummingbirdApp"]

REFRESH = 0.1
"""[s] Screen refresh (10 Hz)."""
NARROW = 110
SHORT = 32
"""Below this many columns the flight tab shows one plot at a time (g cycles them); below
this many rows it drops the recent-messages pane."""
PLOTS = ("track", "height", "error")


class HummingbirdApp(App[None]):
    """The terminal UI."""

    CSS_PATH = "app.tcss"
    TITLE = "hummingbird-gcs"
    BINDINGS = [
        Binding("t", "takeoff", "Take off"),
        Binding("s", "start_pause", "Fly/pause"),
        Binding("h", "hold", "Hold"),
        Binding("l", "land", "Land"),
        Binding("r", "return", "Return"),
        Binding("k", "kill", "KILL"),
        Binding("ctrl+k", "kill", "KILL (from anywhere)", priority=True, show=False),
        Binding("a", "arm", "Arm"),
        Binding("d", "disarm", "Disarm", show=False),
        Binding("c", "connect", "Connect", show=False),
        Binding("p", "param", "Parameter", show=False),
        Binding("m", "fly_mission", "Fly the opened mission", show=False),
        Binding("x", "abort_mission", "Abort the mission", show=False),
        Binding("g", "cycle_plot", "Next plot (narrow screens)", show=False),
        Binding("1", "tab('flight')", "Flight tab", show=False),
        Binding("2", "tab('trajectory')", "Trajectory tab", show=False),
        Binding("3", "tab('mission')", "Mission tab", show=False),
        Binding("4", "tab('messages')", "Messages tab", show=False),
        Binding("escape", "leave_field", "Leave the field (keys act again)", show=False),
        Binding("question_mark,f1", "help", "Help", key_display="?"),
        Binding("q", "quit", "Quit"),
        Binding("ctrl+q", "quit", "Quit", show=False, priority=True),
    ]

    def __init__(
        self,
        operator: OperatorApi,
        *,
        missions_dir: Path = Path("missions"),
        autoconnect: bool = True,
        refresh: float = REFRESH,
    ) -> None:
        super().__init__()
        self.operator = operator
        self.missions_dir = missions_dir
        self.autoconnect = autoconnect
        self.refresh_period = refresh
        self.last_action = ""
        self._actions = 0  # actions started: only the latest one's result is the line's
        self._plot = 0
        self.track = Track()
        """The screen's copy of the operator's track."""
        self._message_count = 0
        self.last_state: OperatorState | None = None

    # -- layout -------------------------------------------------------------------------

    def compose(self) -> ComposeResult:
        # kept by reference: the redraw must find them whatever screen is on top
        self.status_bar = StatusBar(id="status")
        self.banner = Static("", id="banner")
        self.action_line = Label("", id="action")
        self.telemetry = TelemetryPanel(id="telemetry")
        self.recent = EventLog(max_lines=50, id="recent")
        self.plots = (
            TrackPlot(id="plot-track"),
            HeightPlot(id="plot-height"),
            ErrorPlot(id="plot-error"),
        )
        self.form = TrajectoryForm(id="form")
        self.preview = TrackPlot(id="plot-preview")
        self.missions = MissionPanel(self.missions_dir, id="missions")
        self.message_log = EventLog(id="log")
        self.tabs = TabbedContent(initial="flight", id="tabs")
        yield self.status_bar
        yield self.banner
        yield self.action_line
        with self.tabs:
            with TabPane("Flight", id="flight"), Horizontal(id="flight-body"):
                with Vertical(id="flight-left"):
                    yield self.telemetry
                    yield self.recent
                with Vertical(id="plots"):
                    yield from self.plots
            with TabPane("Trajectory", id="trajectory"), Horizontal(id="trajectory-body"):
                yield self.form
                yield self.preview
            with TabPane("Mission", id="mission"):
                yield self.missions
            with TabPane("Messages", id="messages"):
                yield self.message_log
        yield Footer(compact=True, show_command_palette=False)

    def on_mount(self) -> None:
        self._layout(self.size.width, self.size.height)
        self.set_interval(self.refresh_period, self.redraw)
        self.redraw()
        if self.autoconnect:
            self.action_connect()

    def on_resize(self, event: Resize) -> None:
        self._layout(event.size.width, event.size.height)

    def _layout(self, width: int, height: int) -> None:
        self.set_class(width < NARROW, "-narrow")
        self.set_class(height < SHORT, "-short")
        for i, plot in enumerate(self.plots):
            plot.set_class(i == self._plot, "-shown")

    # -- drawing ------------------------------------------------------------------------

    def fetch(self) -> OperatorState:
        """The operator's state now: one snapshot, its new track rows added to the screen's
        copy and its new message lines to the logs."""
        st = self.operator.state(self.track.count, self._message_count)
        self.last_state = st
        self.track.extend(st.track, st.track_count)
        self._message_count = st.message_count
        self.recent.add(st.messages)
        self.message_log.add(st.messages)
        for line in st.messages:  # seen on every tab and size ("KILL NOT confirmed")
            if line.severity <= Severity.ALERT:
                self.notify(line.text, title="ALERT", severity="error", timeout=10)
        return st

    def redraw(self) -> None:
        """Draw the operator's state (10 Hz): one snapshot; hidden plots are not drawn.
        Nothing once the app shuts down: its timer runs on a moment after its screens and
        widgets are gone."""
        if not self.is_running:
            return
        st = self.fetch()
        track = self.track.rows()
        self.status_bar.show(st, typing=isinstance(self.focused, Input))
        self._banner(st)
        self.telemetry.show(st)
        tab = self.tabs.active
        if tab == "flight":
            narrow = self.has_class("-narrow")
            for i, plot in enumerate(self.plots):
                if not narrow or i == self._plot:
                    plot.show(st, track)
        self.form.follow(st.start_point, st.fence, st.max_speed, shown=tab == "trajectory")
        if tab == "trajectory":
            self.preview.show(st, track)
        self.missions.show_result(st.mission_result)

    def _banner(self, st: OperatorState) -> None:
        lost = st.connected and st.link is not None and st.link.state == LinkState.LOST
        self.banner.display = lost
        if lost and st.link is not None:
            self.banner.update(
                f"LINK LOST: nothing from the vehicle for {st.link.silence:.1f} s. "
                "Reconnecting on its own; the vehicle's failsafe holds, then "
                "lands."
            )

    def on_trajectory_form_changed(self, event: TrajectoryForm.Changed) -> None:
        self.preview.preview = event.plan.path if event.plan is not None else None
        if self.last_state is not None:
            self.preview.show(self.last_state, self.track.rows())

    # -- actions ------------------------------------------------------------------------

    def say(self, text: str, refused: bool = False, log: bool = False) -> None:
        """Show an action's result in the action line (a refusal stands out); `log`: a
        refusal of the screen's own, for the message log too (the operator logs its own)."""
        self.last_action = text
        self.action_line.update(f"✗ {text}" if refused else f"✓ {text}")
        self.action_line.set_class(refused, "-refused")
        if refused:
            if log:
                self.operator.note(LogKind.REFUSED, text, Severity.WARNING)
            self.notify(text, title="refused", severity="error", timeout=6)

    def act(self, what: str, fn: Callable[..., str], *args: object) -> None:
        """Run an operator action in a worker thread; say how it ended (in the action line
        if no later action has been started: they end in any order)."""
        self._actions += 1
        number = self._actions

        def work() -> None:
            try:
                result = fn(*args)
            except Refused as exc:
                self.call_from_thread(self._ended, number, f"{what}: {exc}", True)
            else:
                self.call_from_thread(self._ended, number, result, False)

        self.run_worker(work, name=what, group="actions", thread=True)

    def _ended(self, number: int, text: str, refused: bool) -> None:
        if number == self._actions:
            self.say(text, refused)
        elif refused:  # overtaken, but a refusal is still told (the message log has all)
            self.notify(text, title="refused", severity="error", timeout=6)

    def action_connect(self) -> None:
        """Connect to the vehicle (the embedded simulator by default)."""
        self.say("connecting…")
        self.act("connect", self.operator.connect)

    def _motors_start(self, what: str, question: str, key: str, then: Callable[[], None]) -> None:
        """`then()` once the operator confirms (`key` again, or y) when it would start the
        motors of a connected, disarmed vehicle (a stray key must not spin the props); at
        once otherwise (its refusal, if any, comes from the operator)."""
        st = self.fetch()
        if not st.connected or st.telemetry.armed:
            then()
            return
        if isinstance(self.screen, ConfirmScreen):
            return

        def answered(yes: bool | str | None) -> None:
            if yes is True:
                then()
            else:
                self.say(f"{what} cancelled")

        self.push_screen(confirm.motors_start(question, key), answered)

    def action_arm(self) -> None:
        """Arm the vehicle (asking first)."""
        arm = self.operator.arm
        self._motors_start("arm", "Arm the motors?", "a", lambda: self.act("arm", arm))

    def action_disarm(self) -> None:
        """Disarm on the ground."""
        self.act("disarm", self.operator.disarm)

    def action_takeoff(self) -> None:
        """Arm and take off to the take-off height (asking first, from the ground)."""
        self._motors_start(
            "take-off",
            "Arm and take off?",
            "t",
            lambda: self.act("take-off", self.operator.takeoff),
        )

    def action_start_pause(self) -> None:
        """Pause or resume the trajectory flying, or start the one in the form."""
        st = self.fetch()
        finished = st.progress is not None and st.progress[0] >= st.progress[1]
        if st.trajectory is not None and st.streaming and not finished:
            self.act("pause", self.operator.toggle_pause)
            return
        self.form.follow(st.start_point, st.fence, st.max_speed, shown=False)  # where it is now
        plan = self.form.current()
        if plan is None:
            self.say(
                f"start: the trajectory form is not valid: {self.form.error} (tab 2)", True, True
            )
            return
        self.act(f"start {plan.title}", self.operator.start_plan, plan)

    def action_hold(self) -> None:
        """Hold where the vehicle is."""
        self.act("hold", self.operator.hold)

    def action_land(self) -> None:
        """Land where the vehicle is."""
        self.act("land", self.operator.land)

    def action_return(self) -> None:
        """Return home and land."""
        self.act("return", self.operator.return_to_launch)

    def action_kill(self) -> None:
        """Motors off, after a confirmation (k or y confirms)."""
        if isinstance(self.screen, ConfirmScreen):
            return

        def answered(yes: bool | str | None) -> None:
            if isinstance(yes, str):  # hold, land or return instead
                getattr(self, f"action_{yes}")()
            elif yes:
                self.act("kill", self.operator.kill)
            else:
                self.say("kill cancelled")

        self.push_screen(confirm.kill(), answered)

    def action_param(self) -> None:
        """Set a vehicle parameter."""

        def answered(answer: tuple[str, float] | None) -> None:
            if answer is not None:
                self.act(f"set {answer[0]}", self.operator.set_param, *answer)

        self.push_screen(ParamScreen(self.operator.get_parameters()), answered)

    def action_fly_mission(self) -> None:
        """Fly the mission opened in the mission panel."""
        mission = self.missions.mission
        if mission is None:
            self.say("fly mission: open one in the mission tab first (3)", True, True)
            return
        self._motors_start(
            "mission",
            f"Fly the mission {mission.name} (arm, take off)?",
            "m",
            lambda: self.act(
                f"mission {mission.name}", self.operator.fly_mission_file, mission.source
            ),
        )

    def action_abort_mission(self) -> None:
        """Abort the mission: hold, then land."""
        self.act("abort", self.operator.abort_mission)

    def action_cycle_plot(self) -> None:
        """Show the next plot (when there is room for one only)."""
        self._plot = (self._plot + 1) % len(PLOTS)
        self._layout(self.size.width, self.size.height)

    def action_tab(self, tab: str) -> None:
        """Switch tab; on the mission tab the list of missions has the focus."""
        # a focused widget left on the old tab would hand the focus to its neighbour there,
        # and TabbedContent would switch back to it: the tab bar has it (as at start-up)
        self.tabs.query_one(Tabs).focus()
        self.tabs.active = tab
        if tab == "mission":
            self.missions.focus_list()

    def action_leave_field(self) -> None:
        """Take the focus off a text field, so that letters are keys again."""
        self.screen.set_focus(None)

    def action_help(self) -> None:
        """The help screen."""
        if not isinstance(self.screen, HelpScreen):
            self.push_screen(HelpScreen(self.bindings()))

    async def action_quit(self) -> None:
        """Quit, asking first while the vehicle is armed or in the air (a vehicle let go to
        its R/C pilot is disarmed here, and flying)."""
        tel = self.fetch().telemetry
        flying = tel.landed in (LandedState.IN_AIR, LandedState.TAKEOFF, LandedState.LANDING)
        if not (tel.armed or flying):
            self.exit()
            return

        def answered(yes: bool | str | None) -> None:
            if yes is True:
                self.exit()
            else:
                self.say("quit cancelled")

        self.push_screen(confirm.quit_armed(), answered)

    def bindings(self) -> list[Binding]:
        """The app's key bindings (all declared as `Binding`)."""
        return [b for b in self.BINDINGS if isinstance(b, Binding)]

    def get_system_commands(self, screen: Screen) -> Iterable[SystemCommand]:
        """The command palette offers every console action."""
        yield from super().get_system_commands(screen)
        seen = {"quit", "help"}
        for b in self.bindings():
            if b.action in seen or b.action.startswith("tab"):
                continue
            seen.add(b.action)
            yield SystemCommand(
                b.description,
                f"key {b.key_display or b.key}",
                lambda a=b.action: self.run_action(a),
            )
