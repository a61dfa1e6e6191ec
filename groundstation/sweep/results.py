"""A sweep's results: the table of runs (CSV and Parquet), the summary, and the plots.

Columns: `run`, `seed`, each swept key, `passed` (every check of the mission), the tracking
metrics over the whole path (`max_error`, `rms_error` horizontal, `final_error` 3-D, in
metres), and one column per check (`segment.check`). Plots: a heat map of the largest
tracking error for a two-key grid (the mean over repeats), the error against the key for a
one-key grid or list, and a histogram of it otherwise (Monte Carlo).
"""

from __future__ import annotations

import csv
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.sweep.spec import Sweep

__all__ = ["plot", "summary", "write_tables"]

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


def summary(sweep: Sweep, rows: list[dict[str, Any]], seconds: float) -> str:
    """Pass rate, the metric's spread and the worst run with its parameters."""
    passed = sum(1 for r in rows if r["passed"])
    values = np.array([r[METRIC] for r in rows])
    worst = rows[int(np.argmax(values))]
    swept = ", ".join(f"{k} = {worst[k]:g}" for k in _scalar_keys(sweep, rows)) or "-"
    lines = [
        f"sweep {sweep.name}: {len(rows)} runs of {sweep.mission.name} ({sweep.model} model) "
        f"in {seconds:.1f} s",
        f"passed {passed} of {len(rows)} ({100.0 * passed / len(rows):.1f} %)",
        f"largest tracking error: median {np.median(values):.3f} m, "
        f"95th percentile {np.percentile(values, 95):.3f} m, worst {values.max():.3f} m",
        f"worst run: {worst['run']} (seed {worst['seed']}): {swept}",
    ]
    return "\n".join(lines) + "\n"


def _scalar_keys(sweep: Sweep, rows: list[dict[str, Any]]) -> list[str]:
    return [k for k in sweep.keys if k in rows[0] and isinstance(rows[0][k], int | float)]


def plot(sweep: Sweep, rows: list[dict[str, Any]], out: Path) -> Path:
    """The sweep's figure as a PNG in `out`; returns its path."""
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    keys = _scalar_keys(sweep, rows)
    fig, ax = plt.subplots(figsize=(7, 5), layout="constrained")
    if sweep.kind == "grid" and len(keys) == 2:
        _heat_map(ax, fig, rows, keys[0], keys[1])
    elif sweep.kind == "list" and len(keys) > 1:
        points = [r["run"] // sweep.repeats + 1 for r in rows]
        ax.plot(points, [r[METRIC] for r in rows], "o", alpha=0.7)
        ax.set_xticks(sorted(set(points)))
        ax.set_xlabel(f"row of the list ({', '.join(keys)})")
        ax.set_ylabel("largest tracking error [m]")
    elif sweep.kind in ("grid", "list") and len(keys) == 1:
        x = [r[keys[0]] for r in rows]
        ax.plot(x, [r[METRIC] for r in rows], "o", alpha=0.7)
        ax.set_xlabel(keys[0])
        ax.set_ylabel("largest tracking error [m]")
    else:
        values = [r[METRIC] for r in rows]
        ax.hist(values, bins=max(5, min(50, int(math.sqrt(len(values))))))
        ax.set_xlabel("largest tracking error [m]")
        ax.set_ylabel("runs")
    ax.set_title(f"{sweep.name}: {sweep.mission.name}, {len(rows)} runs")
    path = out / f"{METRIC}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _heat_map(ax: Any, fig: Any, rows: list[dict[str, Any]], kx: str, ky: str) -> None:
    cells: dict[tuple[float, float], list[float]] = defaultdict(list)
    for r in rows:
        cells[(r[kx], r[ky])].append(r[METRIC])
    xs = sorted({x for x, _ in cells})
    ys = sorted({y for _, y in cells})
    grid = np.full((len(ys), len(xs)), np.nan)
    for (x, y), v in cells.items():
        grid[ys.index(y), xs.index(x)] = float(np.mean(v))
    image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs])
    ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys])
    ax.set_xlabel(kx)
    ax.set_ylabel(ky)
    for (i, j), v in np.ndenumerate(grid):
        if math.isfinite(v):
            ax.text(j, i, f"{v:.2f}", ha="center", va="center", color="w", fontsize=8)
    fig.colorbar(image, ax=ax, label="largest tracking error [m] (mean over repeats)")
