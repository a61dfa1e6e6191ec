"""A sweep's plot read at a glance: the mission's limit drawn, passing and failing runs in
two colours, repeats side by side, the swept values on the axis (read from the figure's
artists, not its pixels)."""

from __future__ import annotations

import numpy as np

from groundstation.sweep import results
from groundstation.sweep.spec import parse_sweep
from tests.groundstation.test_sweep import ROOT, sweep_text

RECTANGLE = ROOT / "missions" / "rectangle.toml"  # tracking_error = 0.5 on the rectangle


def fake_rows(sweep, errors):
    """A row per run with `errors[run]` as its largest error, passed under 0.5 m."""
    return [
        {"run": r.index, "seed": r.seed, "passed": e < 0.5, "failure": "", "max_error": e}
        for r, e in zip(sweep.runs, errors, strict=True)
    ]


def marker_colours(ax):
    return {line.get_color() for line in ax.lines if line.get_marker() == "o"}


def points_of(ax):
    """(x, y) of every run drawn, in no particular order."""
    return sorted(
        (float(x), float(y))
        for line in ax.lines
        if line.get_marker() == "o"
        for x, y in zip(line.get_xdata(), line.get_ydata(), strict=True)
    )


def test_one_key_plot_has_the_limit_two_colours_the_values_and_repeats_apart():
    sweep = parse_sweep(
        sweep_text('repeats = 2\n[grid]\n"controller.vel_p" = [0.2, 0.3, 0.5]\n', RECTANGLE)
    )
    rows = fake_rows(sweep, [0.3, 0.4, 0.45, 0.6, 0.7, 0.2])
    fig = results.figure(sweep, rows)
    (ax,) = fig.axes
    limit = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
    assert len(limit) == 1 and set(limit[0].get_ydata()) == {0.5}  # horizontal, at 0.5 m
    assert "limit 0.5 m (rectangle)" in limit[0].get_label()
    assert marker_colours(ax) == {results.PASS_COLOUR, results.FAIL_COLOUR}
    red = [ln for ln in ax.lines if ln.get_color() == results.FAIL_COLOUR]
    assert sorted(red[0].get_ydata()) == [0.6, 0.7]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0.2", "0.3", "0.5"]
    assert ax.get_xlabel() == "controller.vel_p"
    xs = [x for x, _ in points_of(ax)]
    assert len(set(xs)) == 6  # each repeat a place of its own
    for value in (0.2, 0.3, 0.5):  # beside its value, within the dodge
        near = [x for x in xs if abs(x - value) < 0.05]
        assert len(near) == 2 and near[0] != near[1]


def test_a_list_of_several_keys_is_plotted_by_row_and_one_changing_key_by_value():
    several = parse_sweep(
        sweep_text(
            'model = "reduced"\n[list]\n"reduced.speed_gain" = [19.6, 11.3]\n'
            '"reduced.speed_tau" = [2.7, 1.4]\n',
            RECTANGLE,
        )
    )
    (ax,) = results.figure(several, fake_rows(several, [0.3, 0.6])).axes
    assert ax.get_xlabel() == "row of the list (reduced.speed_gain, reduced.speed_tau)"
    assert [t.get_text() for t in ax.get_xticklabels()] == ["1", "2"]
    assert marker_colours(ax) == {results.PASS_COLOUR, results.FAIL_COLOUR}
    one = parse_sweep(
        sweep_text(
            '[list]\n"controller.vel_p" = [0.2, 0.3]\n"vehicle.mass" = [0.5, 0.5]\n',
            RECTANGLE,
        )
    )
    (ax,) = results.figure(one, fake_rows(one, [0.3, 0.4])).axes
    assert ax.get_xlabel() == "controller.vel_p"
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0.2", "0.3"]
    assert marker_colours(ax) == {results.PASS_COLOUR}


def test_a_monte_carlo_histogram_and_a_heat_map_show_the_limit_and_the_failures():
    mc = parse_sweep(
        sweep_text('[monte_carlo]\nruns = 20\n"vehicle.mass" = {uniform = [0.4, 0.6]}\n', RECTANGLE)
    )
    (ax,) = results.figure(mc, fake_rows(mc, np.linspace(0.3, 0.7, 20).tolist())).axes
    (limit,) = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
    assert set(limit.get_xdata()) == {0.5}  # vertical, at 0.5 m
    colours = {tuple(p.get_facecolor()) for p in ax.patches}
    assert len(colours) == 2
    grid = parse_sweep(
        sweep_text(
            '[grid]\n"controller.vel_p" = [0.2, 0.3]\n"vehicle.mass" = [0.5, 0.6]\n', RECTANGLE
        )
    )
    fig = results.figure(grid, fake_rows(grid, [0.3, 0.6, 0.4, 0.2]))
    ax, bar = fig.axes
    framed = [p for p in ax.patches if p.get_edgecolor() != (0, 0, 0, 0)]
    assert len(framed) == 1  # the one cell whose run failed
    assert any("1 of 1 failed" in t.get_text() for t in ax.texts)
    assert any(set(ln.get_ydata()) == {0.5} for ln in bar.lines)
