"""A sweep's results: the table of runs (CSV and Parquet), the summary, and the plots.

Columns: `run`, `seed`, each swept key (a vector one column per component), `passed` (every
check of the mission), `failure` (why a run did not fly its path, empty if it did), the
tracking metrics over the whole path (`max_error`, `rms_error` horizontal, `final_error`
3-D, in metres; empty for a run not flown), and one column per check (`segment.check`).
Plots: a heat map of the largest tracking error for a two-key grid (the mean over repeats,
a cell with a failing run framed), the error against the key for a one-key grid or a list
whose rows change one key (the swept values as the ticks), against the row for a list whose
rows change several, and a histogram of it otherwise (Monte Carlo); a vector key's values
are an axis of their own, one place each. Passing and failing runs are drawn in two colours,
the mission's `tracking_error` limits as dashed lines, a point's repeats side by side.
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.sweep.spec import Sweep

__all__ = ["figure", "plot", "summary", "worst_row", "write_tables"]

METRIC = "max_error"
"""What the summary and the plots judge a run by."""


def columns(rows: list[dict[str, Any]]) -> list[str]:
    """Every column in first-seen order (runs of a sweep share them)."""
    out: dict[str, None] = {}
    for row in rows:
        out.update(dict.fromkeys(row))
    return list(out)


def write_tables(rows: list[dict[str, Any]], out: Path) -> tuple[Path, Path]:
    """runs.csv and runs.parquet in `out`; returns their paths."""
    import pyarrow as pa  # noqa: PLC0415
    import pyarrow.parquet as pq  # noqa: PLC0415

    names = columns(rows)
    out.mkdir(parents=True, exist_ok=True)
    csv_path, parquet_path = out / "runs.csv", out / "runs.parquet"
    with csv_path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=names)
        writer.writeheader()
        writer.writerows(rows)
    table = pa.table({name: [row.get(name) for row in rows] for name in names})
    pq.write_table(table, parquet_path)
    return csv_path, parquet_path


def _label(value: Any) -> str:
    """A swept value as the sweep file writes it: a number, or a vector of them."""
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_label(v) for v in value) + "]"
    return (
        f"{value:g}"
        if isinstance(value, int | float) and not isinstance(value, bool)
        else str(value)
    )


def _values(sweep: Sweep, rows: list[dict[str, Any]], key: str) -> list[Any]:
    """Each row's value of `key` (a vector whole, as its columns split it)."""
    return [sweep.runs[r["run"]].values[key] for r in rows]


def _metric(rows: list[dict[str, Any]]) -> np.ndarray:
    return np.array([r[METRIC] for r in rows], dtype=float)


def summary(sweep: Sweep, rows: list[dict[str, Any]], seconds: float) -> str:
    """Pass rate, the metric's spread and the worst run with its parameters."""
    passed = sum(1 for r in rows if r["passed"])
    lines = [
        f"sweep {sweep.name}: {len(rows)} runs of {sweep.mission.name} ({sweep.model} model) "
        f"in {seconds:.1f} s",
        f"passed {passed} of {len(rows)} ({100.0 * passed / len(rows):.1f} %)",
    ]
    failed = [r for r in rows if r["failure"]]
    if failed:
        lines.append(
            f"{len(failed)} of {len(rows)} runs did not fly the path (run {failed[0]['run']}: "
            f"{failed[0]['failure']})"
        )
    worst = worst_row(rows)
    if worst is not None:
        values = _metric(rows)
        flown = values[np.isfinite(values)]
        lines.append(
            f"largest tracking error: median {np.median(flown):.3f} m, "
            f"95th percentile {np.percentile(flown, 95):.3f} m, worst {flown.max():.3f} m"
        )
        lines.append(f"worst run: {worst['run']} (seed {worst['seed']}): {_point(sweep, worst)}")
    return "\n".join(lines) + "\n"


def worst_row(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The row of the largest tracking error (None if no run flew its path)."""
    values = _metric(rows)
    return rows[int(np.nanargmax(values))] if np.isfinite(values).any() else None


def _point(sweep: Sweep, row: dict[str, Any]) -> str:
    """A row's swept values, `key = value, ...` ("-" for none)."""
    values = sweep.runs[row["run"]].values
    return ", ".join(f"{k} = {_label(values[k])}" for k in sweep.keys) or "-"


PASS_COLOUR, FAIL_COLOUR = "tab:green", "tab:red"
"""A run that passed every check of the mission, and one that did not."""
DODGE = 0.3
"""How far apart a point's repeats are drawn, as a fraction of the axis' spacing."""
MAX_TICKS = 20
"""A numeric swept key with more distinct values than this keeps matplotlib's ticks."""


def limits(sweep: Sweep) -> dict[float, list[str]]:
    """The mission's `tracking_error` limits (horizontal, as `max_error`), each with the
    segments that have it."""
    out: dict[float, list[str]] = defaultdict(list)
    for seg in sweep.mission.segments:
        if seg.checks.tracking_error is not None:
            out[seg.checks.tracking_error].append(seg.name)
    return dict(sorted(out.items()))


def single_key(sweep: Sweep, rows: list[dict[str, Any]]) -> str | None:
    """The one swept key whose value changes from point to point (None: none, or several:
    a list whose rows change several keys at once)."""
    if len(sweep.keys) == 1:
        return sweep.keys[0]
    changing = [k for k in sweep.keys if len({_label(v) for v in _values(sweep, rows, k)}) > 1]
    return changing[0] if len(changing) == 1 and sweep.kind == "list" else None


def dodged(x: np.ndarray, rows: list[dict[str, Any]], repeats: int) -> np.ndarray:
    """`x` with each point's repeats side by side (run = point * repeats + repeat),
    spread over `DODGE` of the smallest spacing between points."""
    if repeats <= 1:
        return x
    distinct = np.unique(x[np.isfinite(x)])
    step = float(np.diff(distinct).min()) if len(distinct) > 1 else 1.0
    repeat = np.array([r["run"] % repeats for r in rows], dtype=float)
    return x + (repeat / (repeats - 1) - 0.5) * DODGE * step


def _scatter(ax: Any, x: np.ndarray, rows: list[dict[str, Any]], metric: np.ndarray) -> None:
    """The runs flown, passing and failing in two colours (the legend counts them)."""
    passed = np.array([bool(r["passed"]) for r in rows])
    flown = np.isfinite(metric)
    for mask, colour, word in ((passed, PASS_COLOUR, "passed"), (~passed, FAIL_COLOUR, "failed")):
        pick = mask & flown
        if pick.any():
            ax.plot(
                x[pick], metric[pick], "o", color=colour, alpha=0.8, label=f"{word} ({pick.sum()})"
            )


def _limit_lines(ax: Any, sweep: Sweep, vertical: bool = False) -> None:
    """The mission's limits, dashed, each named."""
    for limit, segments in limits(sweep).items():
        label = f"limit {limit:g} m ({', '.join(segments)})"
        line = ax.axvline if vertical else ax.axhline
        line(limit, color="black", linestyle="--", linewidth=1, label=label)


def plot(sweep: Sweep, rows: list[dict[str, Any]], out: Path) -> Path:
    """The sweep's figure as a PNG in `out`; returns its path."""
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig = figure(sweep, rows)
    path = out / f"{METRIC}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def figure(sweep: Sweep, rows: list[dict[str, Any]]) -> Any:
    """The sweep's figure (matplotlib, not yet saved): the largest tracking error of each
    run against the swept key, the mission's limit dashed, passing and failing runs in two
    colours, a point's repeats side by side (or a heat map, or a histogram; module doc)."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    keys = sweep.keys
    metric = _metric(rows)
    key = single_key(sweep, rows) if sweep.kind in ("grid", "list") else None
    fig, ax = plt.subplots(figsize=(7, 5), layout="constrained")
    if sweep.kind == "grid" and len(keys) == 2:
        _heat_map(
            ax,
            fig,
            _axis(_values(sweep, rows, keys[0])),
            _axis(_values(sweep, rows, keys[1])),
            metric,
            np.array([bool(r["passed"]) for r in rows]),
            limits(sweep),
        )
        ax.set_xlabel(keys[0])
        ax.set_ylabel(keys[1])
    elif key is not None:
        x, labels = _axis(_values(sweep, rows, key))
        _scatter(ax, dodged(x, rows, sweep.repeats), rows, metric)
        if labels is not None:
            ax.set_xticks(range(len(labels)), labels)
        elif len(set(x.tolist())) <= MAX_TICKS:
            ticks = sorted(set(x.tolist()))
            ax.set_xticks(ticks, [_label(v) for v in ticks])
        ax.set_xlabel(key)
    elif sweep.kind == "list":
        points = np.array([r["run"] // sweep.repeats + 1 for r in rows], dtype=float)
        _scatter(ax, dodged(points, rows, sweep.repeats), rows, metric)
        ax.set_xticks(sorted(set(points.tolist())), [f"{p:g}" for p in sorted(set(points))])
        ax.set_xlabel(f"row of the list ({', '.join(keys)})")
    else:
        passed = np.array([bool(r["passed"]) for r in rows])
        flown = np.isfinite(metric)
        groups = [metric[flown & passed], metric[flown & ~passed]]
        bins = max(5, min(50, int(math.sqrt(max(1, flown.sum())))))
        ax.hist(
            groups,
            bins=bins,
            stacked=True,
            color=[PASS_COLOUR, FAIL_COLOUR],
            label=[f"passed ({len(groups[0])})", f"failed ({len(groups[1])})"],
        )
        _limit_lines(ax, sweep, vertical=True)
        ax.set_xlabel("largest tracking error [m]")
        ax.set_ylabel("runs")
    if not (sweep.kind == "grid" and len(keys) == 2) and sweep.kind in ("grid", "list"):
        _limit_lines(ax, sweep)
        ax.set_ylabel("largest tracking error [m]")
    if ax.get_legend_handles_labels()[0]:  # nothing flown, no limit: no legend
        ax.legend(loc="best", fontsize=8)
    repeats = f", {sweep.repeats} repeats side by side" if sweep.repeats > 1 else ""
    ax.set_title(f"{sweep.name}: {sweep.mission.name}, {len(rows)} runs{repeats}")
    return fig


def _axis(values: list[Any]) -> tuple[np.ndarray, list[str] | None]:
    """Positions of `values` along an axis, and its tick labels: the numbers themselves, or
    for vectors (and anything else) one place per distinct value, in the order met."""
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return np.array(values, dtype=float), None
    labels = list(dict.fromkeys(_label(v) for v in values))
    return np.array([labels.index(_label(v)) for v in values], dtype=float), labels


def _heat_map(
    ax: Any,
    fig: Any,
    x: tuple[np.ndarray, list[str] | None],
    y: tuple[np.ndarray, list[str] | None],
    metric: np.ndarray,
    passed: np.ndarray,
    limit: dict[float, list[str]],
) -> None:
    """The metric's mean over each cell's flown runs (repeats), a cell for each pair; a
    cell with a failing run framed in the failing colour and its count written; the
    mission's limits marked on the colour bar."""
    (xv, xl), (yv, yl) = x, y
    xs, ys = sorted(set(xv.tolist())), sorted(set(yv.tolist()))
    cells: dict[tuple[float, float], list[float]] = defaultdict(list)
    failed: dict[tuple[float, float], int] = defaultdict(int)
    for a, b, v, ok in zip(xv, yv, metric, passed, strict=True):
        cells[(a, b)].append(v)
        failed[(a, b)] += not ok
    grid = np.full((len(ys), len(xs)), np.nan)
    for (a, b), v in cells.items():
        flown = [m for m in v if math.isfinite(m)]
        if flown:
            grid[ys.index(b), xs.index(a)] = float(np.mean(flown))
    image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), xl if xl is not None else [f"{v:g}" for v in xs])
    ax.set_yticks(range(len(ys)), yl if yl is not None else [f"{v:g}" for v in ys])
    for (a, b), n in failed.items():
        i, j = ys.index(b), xs.index(a)
        text = f"{grid[i, j]:.2f}" if math.isfinite(grid[i, j]) else "-"
        if n:
            text += f"\n{n} of {len(cells[(a, b)])} failed"
            frame = (j - 0.5, i - 0.5)
            ax.add_patch(_rectangle(frame, edgecolor=FAIL_COLOUR))
        ax.text(j, i, text, ha="center", va="center", color="w", fontsize=8)
    bar = fig.colorbar(image, ax=ax, label="largest tracking error [m] (mean over repeats)")
    for value in limit:
        bar.ax.axhline(value, color="black", linestyle="--", linewidth=1.5)


def _rectangle(corner: tuple[float, float], edgecolor: str) -> Any:
    """A cell's frame (1 x 1 from its lower left corner)."""
    from matplotlib.patches import Rectangle  # noqa: PLC0415

    return Rectangle(corner, 1, 1, fill=False, edgecolor=edgecolor, linewidth=2)
