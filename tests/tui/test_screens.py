"""The terminal UI's screens with Textual's Pilot, not connected: the trajectory form
refusing impossible values in place, the mission list's keys, the messages tab and the
alerts, the help and the command palette, small and large terminals."""

from __future__ import annotations

import numpy as np
from textual.widgets import Input, Select

from common.mavlink.dialect import Severity
from groundstation.console.message_log import LogKind
from groundstation.tui.screens.help import HelpScreen
from groundstation.tui.widgets.trajectory_form import TrajectoryForm
from tests.tui.conftest import plain


async def test_the_form_refuses_impossible_values_in_place(offline):
    app, _ = offline
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("2")
        form = app.query_one(TrajectoryForm)
        app.query_one("#traj-kind", Select).value = "rectangle"
        await pilot.pause()
        assert form.plan is not None
        form.set_value("speed", "fast")
        await pilot.pause()
        assert form.plan is None and "speed: must be a number" in form.error
        assert app.query_one("#rectangle-speed", Input).has_class("-invalid")
        assert "speed: must be a number" in str(app.query_one("#traj-status").render())
        form.set_value("speed", "0.5")
        form.set_value("corner_radius", "3")
        await pilot.pause()
        assert "corner_radius" in form.error and "does not fit" in form.error
        assert not app.query_one("#rectangle-speed", Input).has_class("-invalid")
        assert app.query_one("#rectangle-corner_radius", Input).has_class("-invalid")
        await pilot.press("s")
        await pilot.pause()
        assert "not valid" in app.last_action and "does not fit" in app.last_action
        app.query_one("#traj-kind", Select).value = "circle"
        await pilot.pause()
        form.set_value("radius", "30")
        form.set_value("period", "200")
        await pilot.pause()
        assert "geofence" in form.error
        form.set_value("radius", "2")
        form.set_value("period", "1")
        await pilot.pause()
        assert "more than the vehicle's" in form.error
        form.set_value("period", "20")
        await pilot.pause()
        assert form.plan is not None and len(form.plan.path) > 100
        # from (0, 0) above home at start angle 0: the centre is 2 m west
        radius = np.hypot(form.plan.path[:, 0] + 2.0, form.plan.path[:, 1])
        assert np.allclose(radius, 2.0, atol=1e-6)


async def test_the_form_plans_again_with_its_children_gone(offline):
    # as the app shuts down: its children are removed while the 10 Hz redraw still runs
    app, _ = offline
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("2")
        form = app.query_one(TrajectoryForm)
        await pilot.pause()
        assert form.plan is not None
        await form.remove_children()
        form.follow((5.0, 5.0, 3.0), form.fence, form.max_speed, shown=True)
        assert form.plan is not None and form.plan.start == (5.0, 5.0, 3.0)


async def test_a_redraw_once_the_app_has_shut_down_draws_nothing(offline):
    # the redraw's timer outlives the screens a moment as the app shuts down: its tick then
    # raised ScreenStackError (asking for the focused widget) or NoMatches (a widget gone)
    app, _ = offline
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("2")
    assert not app.is_running and not app.screen_stack
    app.redraw()


async def test_the_mission_list_has_the_keys_and_a_text_field_says_it_has_them(offline):
    # an operator on the mission tab picks a mission with the arrows and Enter, then goes
    # back to the flight tab: the digits and letters must stay keys, not typed into the path
    app, _ = offline
    async with app.run_test(size=(160, 48)) as pilot:
        await pilot.press("3")
        assert app.focused is app.query_one("#mission-list")
        await pilot.press("down", "enter")
        assert "opened" in str(app.query_one("#mission-error").render())
        await pilot.press("1")
        assert app.tabs.active == "flight"
        await pilot.press("3")
        app.query_one("#mission-path", Input).focus()
        await pilot.pause(0.3)
        assert "TYPING: Esc for keys" in plain(app.status_bar.render())
        await pilot.press(*"missions/smoke.toml", "enter")
        await pilot.pause(0.3)
        assert app.focused is app.query_one("#mission-list")  # opened: keys act again
        assert "TYPING" not in plain(app.status_bar.render())


async def test_messages_written_while_their_tab_is_hidden_wrap_at_its_width(offline):
    app, op = offline
    async with app.run_test(size=(160, 48)) as pilot:
        await pilot.press("4")
        await pilot.pause(0.3)
        await pilot.press("1")
        await pilot.pause(0.3)
        op.note(LogKind.INFO, "a message written while the messages tab is hidden, not wrapped")
        await pilot.pause(0.5)
        await pilot.press("4")
        await pilot.pause(0.5)
        lines = [str(line.text) for line in app.message_log.lines]
        assert any("a message written while the messages tab is hidden" in t for t in lines)


async def test_an_alert_is_a_toast_on_every_tab_and_size(offline):
    # at 80x24 the recent messages are hidden: "KILL NOT confirmed" was on tab 4 only
    app, op = offline
    async with app.run_test(size=(80, 24)) as pilot:
        op.note(LogKind.INFO, "KILL NOT confirmed: testing", Severity.EMERGENCY)
        await pilot.pause(0.5)
        assert any("KILL NOT confirmed" in n.message for n in app._notifications)


async def test_help_lists_every_binding_and_the_palette_offers_the_actions(offline):
    app, _ = offline
    async with app.run_test(size=(120, 40)) as pilot:
        await pilot.press("question_mark")
        await pilot.pause()
        assert isinstance(app.screen, HelpScreen)
        text = plain(app.screen.keys)
        first = {}
        for b in app.BINDINGS:
            first.setdefault(b.action, b.description)
            assert (b.key_display or b.key) in text
        rows = [line.split() for line in text.splitlines()]
        for action, description in first.items():
            assert any(" ".join(r).endswith(description) for r in rows), action
        await pilot.press("escape")
        await pilot.pause()
        assert not isinstance(app.screen, HelpScreen)
        titles = {c.title for c in app.get_system_commands(app.screen)}
        assert {"Take off", "KILL", "Land", "Return", "Fly the opened mission"} <= titles


async def test_small_and_large_terminals(offline):
    app, _ = offline
    async with app.run_test(size=(80, 24)) as pilot:
        assert app.has_class("-narrow") and app.has_class("-short")
        shown = [p.id for p in app.query("#plots > PlotextPlot") if p.display]
        assert shown == ["plot-track"]
        await pilot.press("g")
        await pilot.pause()
        assert [p.id for p in app.query("#plots > PlotextPlot") if p.display] == ["plot-height"]
        await pilot.resize_terminal(160, 50)
        await pilot.pause()
        assert not app.has_class("-narrow") and not app.has_class("-short")
        assert len([p for p in app.query("#plots > PlotextPlot") if p.display]) == 3
