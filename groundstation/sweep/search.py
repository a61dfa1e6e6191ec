"""A search for gains that hold for every run of a sweep: the speed and position loops'
gains that make the worst tracking error across the sweep's vehicles least.

A search file (TOML, docs/sweeps.md) names a sweep file, whose runs (Table II's twelve
identified vehicles, say) every candidate flies, and the gains to search with their bounds.
Each candidate is judged by its worst run: the largest horizontal tracking error over the
mission's path (`max_error`, as a sweep reports it), a run that did not fly its path counting
as `FAILED`. The optimizer is scipy's `differential_evolution` (seeded, so the same file gives
the same search), its population started from the mission's own gains (the paper's) so the
result is never worse than they are on these runs. The candidates of a generation are flown
as the tasks of a sweep, on this machine's cores or a Dask cluster (`groundstation.sweep
.runner`), one task each.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from common.param_schema import ParamError, read_text
from groundstation.mission.errors import read_toml
from groundstation.sweep.flight import Task
from groundstation.sweep.params import check_values, run_params
from groundstation.sweep.spec import Sweep, SweepError, load_sweep
from groundstation.tune.param_file import SIM_KEYS

__all__ = [
    "Candidate",
    "Search",
    "SearchError",
    "judge",
    "load_search",
    "parse_search",
    "search",
]

KEYS = tuple(f"controller.{name}" for name in SIM_KEYS.values())
"""What a search may vary: the speed and position PIDs' gains (the ones with MAVLink names,
so that the result can be set on any vehicle in a mission's [params])."""
TOP_KEYS = ("name", "sweep", "generations", "population", "seed", "gains")
FAILED = 1000.0
"""[m] The error a run that did not fly its path counts as (finite: the optimizer ranks it)."""
MAX_CANDIDATES = 100_000
"""Candidates in one search at most (each flies every run of its sweep)."""


class SearchError(ValueError):
    """A search file that cannot be run: one line naming the file, the line and the key."""


@dataclass(frozen=True)
class Search:
    """A validated search file."""

    name: str
    source: str
    sweep: Sweep
    keys: tuple[str, ...]
    bounds: tuple[tuple[float, float], ...]
    start: tuple[float, ...]
    """The mission's own value of each key (its vehicle's gains, the paper's)."""
    generations: int
    population: int
    """Candidates per generation for each key (scipy's `popsize`)."""
    seed: int

    @property
    def candidates(self) -> int:
        """Candidates flown at most: the first population and each generation's."""
        return self.population * len(self.keys) * (self.generations + 1)


@dataclass(frozen=True)
class Candidate:
    """One set of gains and how the sweep's runs flew with it."""

    generation: int
    values: tuple[float, ...]
    worst: float
    """[m] The largest tracking error of its runs (`FAILED` for a run not flown)."""
    median: float
    passed: int
    """Runs that passed every check of the mission."""
    rows: list[dict[str, Any]] = field(repr=False, compare=False, default_factory=list)


def load_search(path: str | Path) -> Search:
    """Read and validate a search file (its sweep and mission files too)."""
    try:
        text = read_text(path, "search file")
    except ParamError as exc:
        raise SearchError(str(exc)) from None
    return parse_search(text, str(path))


def parse_search(text: str, source: str = "<search>") -> Search:
    """Validate search text; relative sweep paths are taken from its directory."""
    data, fail_at = read_toml(text, source, SearchError)

    def fail(key: str | None, message: str, table: str | None = None) -> SearchError:
        return fail_at(table, key, message)

    for key in data:
        if key not in TOP_KEYS:
            raise fail(key, f"unknown key (expected one of {', '.join(TOP_KEYS)})")
    raw = data.get("sweep")
    if not isinstance(raw, str) or not raw:
        raise fail("sweep" if "sweep" in data else None, "'sweep' (a sweep file) is needed")
    path = Path(raw) if Path(raw).is_absolute() else Path(source).parent / raw
    try:
        sweep = load_sweep(path)
    except SweepError as exc:
        raise fail("sweep", str(exc)) from None
    gains = data.get("gains")
    if not isinstance(gains, dict) or not gains:
        raise fail(None, "a [gains] table of 'section.field' = [low, high] is needed")
    keys, bounds, start = _gains(gains, sweep, path.name, fail)
    generations = _integer(data, "generations", 10, 1, 1000, fail)
    population = _integer(data, "population", 8, 1, 1000, fail)
    if population * len(keys) < 5:
        raise fail("population", f"{population} x {len(keys)} keys: at least 5 candidates needed")
    search = Search(
        name=str(data.get("name", Path(source).stem)),
        source=source,
        sweep=sweep,
        keys=tuple(keys),
        bounds=tuple(bounds),
        start=tuple(start),
        generations=generations,
        population=population,
        seed=_integer(data, "seed", 1, 0, 2**31 - 1, fail),
    )
    if search.candidates * len(sweep.runs) > MAX_CANDIDATES * 10:
        raise fail(
            "generations", f"{search.candidates} candidates of {len(sweep.runs)} runs: too many"
        )
    return search


def _gains(
    gains: dict[str, Any], sweep: Sweep, sweep_name: str, fail: Any
) -> tuple[list[str], list[tuple[float, float]], list[float]]:
    """The [gains] table's keys, bounds, and the mission's own value of each."""
    _, flown, _ = run_params(sweep.mission, {})
    keys, bounds, start = [], [], []
    for key, pair in gains.items():
        where: dict[str, Any] = {"key": key, "table": "gains"}
        if key not in KEYS:
            raise fail(message=f"not a gain a search may vary (one of {', '.join(KEYS)})", **where)
        if key in sweep.keys:
            raise fail(message=f"the sweep {sweep_name} varies it already", **where)
        ok = isinstance(pair, list) and len(pair) == 2 and all(_number(v) for v in pair)
        if not ok or not pair[0] < pair[1]:
            raise fail(message="must be [low, high], two numbers, low below high", **where)
        try:
            check_values({key: float(pair[0])})
            check_values({key: float(pair[1])})
        except ParamError as exc:
            raise fail(message=str(exc), **where) from None
        own = float(getattr(flown.controller, key.partition(".")[2]))
        if not pair[0] <= own <= pair[1]:
            raise fail(message=f"must hold the mission's own value {own:g}", **where)
        keys.append(key)
        bounds.append((float(pair[0]), float(pair[1])))
        start.append(own)
    return keys, bounds, start


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _integer(data: dict[str, Any], key: str, default: int, lo: int, hi: int, fail: Any) -> int:
    value = data.get(key, default)
    if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
        raise fail(key, f"must be a whole number from {lo} to {hi}, not {value!r}")
    return value


def task_of(spec: Search, values: Sequence[float] | np.ndarray) -> Task:
    """The sweep's runs with the gains `values` set: one task."""
    gains = dict(zip(spec.keys, (float(v) for v in values), strict=True))
    runs = tuple(replace(run, values={**run.values, **gains}) for run in spec.sweep.runs)
    sweep = spec.sweep
    return Task(sweep.mission_text, str(sweep.mission_file), sweep.model, runs)


def judge(
    generation: int, values: Sequence[float] | np.ndarray, rows: list[dict[str, Any]]
) -> Candidate:
    """A candidate's figures from its runs' rows."""
    errors = np.array(
        [
            FAILED if r["failure"] or not math.isfinite(r["max_error"]) else r["max_error"]
            for r in rows
        ]
    )
    return Candidate(
        generation,
        tuple(float(v) for v in values),
        float(errors.max()),
        float(np.median(errors)),
        sum(1 for r in rows if r["passed"]),
        rows,
    )


def _error(row: dict[str, Any]) -> float:
    """A run's largest tracking error; `FAILED` if it did not fly its path."""
    return FAILED if row["failure"] or not math.isfinite(row["max_error"]) else row["max_error"]


Fly = Callable[[list[Task]], list[dict[str, Any]]]
"""Flies tasks and returns their rows in the tasks' order (`run_local`, `run_on_cluster`)."""


def search(
    spec: Search, fly: Fly, generation_done: Callable[[int, Candidate], None]
) -> list[Candidate]:
    """Every candidate flown, in order (the start, the mission's own gains, first); the
    best is the one of least `worst` (ties: more passed)."""
    from scipy.optimize import differential_evolution  # noqa: PLC0415

    flown: list[Candidate] = []
    n = len(spec.sweep.runs)

    def fly_generation(_: object, population: Iterable[np.ndarray]) -> list[float]:
        # differential_evolution's `workers`: called with each generation's candidates
        xs = [np.asarray(x, dtype=float) for x in population]
        rows = fly([task_of(spec, x) for x in xs])
        generation = len({c.generation for c in flown})
        made = [judge(generation, x, rows[i * n : (i + 1) * n]) for i, x in enumerate(xs)]
        flown.extend(made)
        generation_done(generation, best(flown))
        return [c.worst for c in made]

    differential_evolution(
        lambda x: math.nan,  # never called: fly_generation flies the candidates
        spec.bounds,
        x0=np.array(spec.start),
        popsize=spec.population,
        maxiter=spec.generations,
        seed=spec.seed,
        polish=False,
        updating="deferred",
        workers=fly_generation,
        init="latinhypercube",
    )
    return flown


def best(candidates: list[Candidate]) -> Candidate:
    """The least worst error; of equal ones, the most passed, then the earliest."""
    return min(candidates, key=lambda c: (c.worst, -c.passed))
