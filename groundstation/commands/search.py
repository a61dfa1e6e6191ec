"""`groundstation search`: find the gains that fly every run of a sweep best (its worst run
least), with scipy's differential evolution on the batched simulator.

    groundstation search SEARCH.toml [--out DIR] [--workers N] [--scheduler tcp://HOST:8786]

Prints each generation's best, then the mission's own gains beside the best found (worst,
median, passed), and writes gains.toml (`sim --params` and a mission's [params]),
candidates.csv (every candidate flown) and search.json. Exit status 0 when the search ran, 2
for a bad search file or argument, 3 when the scheduler cannot be reached, 130 after Ctrl-C.
"""

from __future__ import annotations

import argparse
import csv
import json
import signal
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from groundstation.commands.args import EXIT_LINK, EXIT_OK, UsageError
from groundstation.commands.sweep import (
    interrupted,
    out_directory,
    scheduler_address,
    task_runner,
    workers_count,
)

if TYPE_CHECKING:
    from groundstation.sweep.search import Candidate, Search

__all__ = ["add_search_parser", "run_search"]


def add_search_parser(sub: argparse._SubParsersAction) -> None:
    """The `search` subcommand."""
    search = sub.add_parser(
        "search",
        help="search for gains that fly every run of a sweep (differential evolution)",
        description="Search the speed and position loops' gains for those whose worst run "
        "of a sweep (Table II's twelve vehicles, say) tracks best: each candidate flies "
        "every run of the search file's sweep on the batched simulator, on this "
        "machine's cores or a Dask cluster (docs/sweeps.md). Writes gains.toml, "
        "candidates.csv and search.json.",
    )
    search.add_argument("search", type=Path, metavar="SEARCH", help="the search file (TOML)")
    search.add_argument(
        "--out", type=Path, metavar="DIR", help="where it goes (default: logs/TIME-search-NAME)"
    )
    where = search.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=workers_count, metavar="N", help="processes (default: every core)"
    )
    where.add_argument(
        "--scheduler",
        type=scheduler_address,
        metavar="URL",
        help="run on the Dask cluster of this scheduler (tcp://HOST:8786)",
    )
    search.set_defaults(run=run_search)


def run_search(args: argparse.Namespace) -> int:
    """Load, search, write; Ctrl-C at any point stops it at once, in one line."""
    made: list[Path] = []
    previous = signal.signal(signal.SIGINT, lambda *_: interrupted("search", made))
    try:
        return _search(args, made)
    finally:
        signal.signal(signal.SIGINT, previous)


def _search(args: argparse.Namespace, made: list[Path]) -> int:
    try:
        import scipy  # noqa: F401

        from groundstation.sweep.runner import SchedulerError
    except ImportError as exc:
        raise UsageError(
            f"a search needs {exc.name}: pip install 'hummingbird-gcs[sweep]'"
        ) from None
    from groundstation.sweep.search import SearchError, best, load_search, search

    try:
        spec = load_search(args.search)
    except SearchError as exc:
        raise UsageError(str(exc)) from None
    out = out_directory(args.out, "search", spec.name, "search.json", made)
    runs = len(spec.sweep.runs)
    started = time.perf_counter()
    try:
        with task_runner(args.scheduler, args.workers) as runner:
            print(
                f"search {spec.name}: {', '.join(spec.keys)}; up to {spec.candidates} "
                f"candidates, each the {runs} runs of {spec.sweep.name} "
                f"({spec.sweep.mission.name}, {spec.sweep.model} model), on {runner.where}; {out}"
            )

            def generation_done(generation: int, top: Candidate) -> None:
                print(
                    f"generation {generation}: best {_figures(top, runs)} with "
                    f"{_values(spec, top)} ({time.perf_counter() - started:.0f} s)",
                    flush=True,
                )

            flown = search(spec, lambda tasks: runner.fly(tasks, lambda n: None), generation_done)
            workers, where = runner.workers, runner.where
    except SchedulerError as exc:
        print(f"groundstation search: {exc}", file=sys.stderr)
        return EXIT_LINK
    seconds = time.perf_counter() - started
    own, found = flown[0], best(flown)
    print(f"the mission's own gains: {_figures(own, runs)} with {_values(spec, own)}")
    print(f"the best found:          {_figures(found, runs)} with {_values(spec, found)}")
    print(f"{len(flown)} candidates, {len(flown) * runs} runs in {seconds:.0f} s on {where}")
    try:
        written = _write(spec, flown, out, seconds, workers, where)
    except OSError as exc:
        raise UsageError(f"--out {out}: cannot write the results: {exc.strerror or exc}") from None
    print(f"results: {', '.join(str(p) for p in written)}")
    return EXIT_OK


def _figures(c: Candidate, runs: int) -> str:
    return f"worst {c.worst:.3f} m, median {c.median:.3f} m, passed {c.passed} of {runs}"


def _values(spec: Search, c: Candidate) -> str:
    return ", ".join(
        f"{k.partition('.')[2]} {v:.4g}" for k, v in zip(spec.keys, c.values, strict=True)
    )


def _write(
    spec: Search, flown: list[Candidate], out: Path, seconds: float, workers: int, where: str
) -> list[Path]:
    """gains.toml, candidates.csv and search.json in `out`."""
    from groundstation.sweep.search import best
    from groundstation.tune.param_file import SIM_KEYS, gains_file_text

    own, found = flown[0], best(flown)
    runs = len(spec.sweep.runs)
    names = {f"controller.{sim}": px4 for px4, sim in SIM_KEYS.items()}
    gains = out / "gains.toml"
    gains.write_text(
        gains_file_text(
            [
                f"groundstation search {spec.source}: the least worst tracking error on the "
                f"{runs} runs of {spec.sweep.name} ({spec.sweep.mission.name}, {spec.sweep.model})",
                f"found: {_figures(found, runs)}; the mission's own gains: {_figures(own, runs)}",
            ],
            {names[k]: v for k, v in zip(spec.keys, found.values, strict=True)},
        ),
        encoding="utf-8",
    )
    table = out / "candidates.csv"
    with table.open("w", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        writer.writerow(["generation", *spec.keys, "worst", "median", "passed"])
        for c in flown:
            writer.writerow([c.generation, *c.values, c.worst, c.median, c.passed])
    summary = out / "search.json"

    def figures(c: Candidate) -> dict[str, object]:
        values = dict(zip(spec.keys, c.values, strict=True))
        return {"values": values, "worst": c.worst, "median": c.median, "passed": c.passed}

    summary.write_text(
        json.dumps(
            {
                "search": spec.source,
                "sweep": str(spec.sweep.source),
                "mission": spec.sweep.mission.name,
                "model": spec.sweep.model,
                "runs_per_candidate": runs,
                "bounds": dict(zip(spec.keys, spec.bounds, strict=True)),
                "seed": spec.seed,
                "generations": max(c.generation for c in flown),
                "candidates": len(flown),
                "seconds": seconds,
                "workers": workers,
                "where": where,
                "own": figures(own),
                "best": figures(found),
            },
            indent=2,
        )
        + "\n",
        encoding="utf-8",
    )
    return [gains, table, summary]
