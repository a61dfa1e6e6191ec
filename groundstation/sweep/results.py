"""A sweep's results: the table of runs (CSV and Parquet), the summary, and the plots.

Columns: `run`, `seed`, each swept key (a vector one column per component), `passed` (every
check of the mission), `failure` (why a run did not fly its path, empty if it did), the
tracking metrics over the whole path (`max_error`, `rms_error` horizontal, `final_error`
3-D, in metres; empty for a run not flown), and one column per check (`segment.check`).
Plots: a heat map of the largest tracking error for a two-key grid (the mean over repeats),
the error against the key for a one-key grid or list, and a histogram of it otherwise
(Monte Carlo); a vector key's values are an axis of their own, one place each.
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.sweep.spec import Sweep

__all__ = ["plot", "summary", "worst_row", "write_tables"]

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


def plot(sweep: Sweep, rows: list[dict[str, Any]], out: Path) -> Path:
    """The sweep's figure as a PNG in `out`; returns its path."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    keys = sweep.keys
    metric = _metric(rows)
    fig, ax = plt.subplots(figsize=(7, 5), layout="constrained")
    if sweep.kind == "grid" and len(keys) == 2:
        _heat_map(
            ax,
            fig,
            _axis(_values(sweep, rows, keys[0])),
            _axis(_values(sweep, rows, keys[1])),
            metric,
        )
        ax.set_xlabel(keys[0])
        ax.set_ylabel(keys[1])
    elif sweep.kind == "list" and len(keys) > 1:
        points = [r["run"] // sweep.repeats + 1 for r in rows]
        ax.plot(points, metric, "o", alpha=0.7)
        ax.set_xticks(sorted(set(points)))
        ax.set_xlabel(f"row of the list ({', '.join(keys)})")
        ax.set_ylabel("largest tracking error [m]")
    elif sweep.kind in ("grid", "list") and len(keys) == 1:
        x, labels = _axis(_values(sweep, rows, keys[0]))
        ax.plot(x, metric, "o", alpha=0.7)
        if labels is not None:
            ax.set_xticks(range(len(labels)), labels)
        ax.set_xlabel(keys[0])
        ax.set_ylabel("largest tracking error [m]")
    else:
        flown = metric[np.isfinite(metric)]
        ax.hist(flown, bins=max(5, min(50, int(math.sqrt(max(1, len(flown)))))))
        ax.set_xlabel("largest tracking error [m]")
        ax.set_ylabel("runs")
    ax.set_title(f"{sweep.name}: {sweep.mission.name}, {len(rows)} runs")
    path = out / f"{METRIC}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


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
) -> None:
    """The metric's mean over each cell's flown runs (repeats), a cell for each pair."""
    (xv, xl), (yv, yl) = x, y
    xs, ys = sorted(set(xv.tolist())), sorted(set(yv.tolist()))
    cells: dict[tuple[float, float], list[float]] = defaultdict(list)
    for a, b, v in zip(xv, yv, metric, strict=True):
        cells[(a, b)].append(v)
    grid = np.full((len(ys), len(xs)), np.nan)
    for (a, b), v in cells.items():
        flown = [m for m in v if math.isfinite(m)]
        if flown:
            grid[ys.index(b), xs.index(a)] = float(np.mean(flown))
    image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), xl if xl is not None else [f"{v:g}" for v in xs])
    ax.set_yticks(range(len(ys)), yl if yl is not None else [f"{v:g}" for v in ys])
    for (i, j), v in np.ndenumerate(grid):
        if math.isfinite(v):
            ax.text(j, i, f"{v:.2f}", ha="center", va="center", color="w", fontsize=8)
    fig.colorbar(image, ax=ax, label="largest tracking error [m] (mean over repeats)")
