"""Sweep files: which mission to fly and which vehicle and controller parameters to vary.

A sweep file (TOML, docs/sweeps.md) names a mission file, whose path and checks every run
flies, and one way of choosing the runs' parameters:

- `[grid]`: every combination of the listed values (`key = [v1, v2, ...]`, or
  `{from = a, to = b, steps = n}`);
- `[list]`: rows given column by column (every key a list of the same length), such as
  Table II's twelve identified vehicles;
- `[monte_carlo]`: `runs` draws, each key `{uniform = [lo, hi]}` or `{normal = [mean, std]}`.

Keys are `section.field` of the simulator's parameter files ([vehicle], [sensors],
[environment], [controller], [estimator]) or of the reduced model ([reduced]). Each point is
flown `repeats` times with its own seed (`seed`, `seed + 1`, ...). Every problem is one
`SweepError` line naming the file, the line and the key, as for missions.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from common.param_schema import ParamError, read_text
from groundstation.mission.errors import TomlLines, read_toml
from groundstation.mission.schema import Mission, MissionError, parse_mission

__all__ = ["Run", "Sweep", "SweepError", "load_sweep", "parse_sweep"]

KINDS = ("grid", "list", "monte_carlo")
TOP_KEYS = ("name", "mission", "model", "seed", "repeats", "runs_per_task", *KINDS)
MAX_RUNS = 100_000
"""Runs in one sweep at most (a 140 s flight each: a day of one machine's work)."""
MAX_PER_TASK = 100
"""Runs in one task at most (a task keeps its runs' samples: 100 of 150 s take 90 MB)."""
MODELS = ("full", "reduced")
IDLE_KEYS = {
    "full": ("commander.", "battery.", "reduced."),
    "reduced": (
        "commander.",
        "battery.",
        "sensors.",
        "estimator.",
        *("environment.wind", "environment.gust"),
    ),
}
"""Keys (by prefix) a sweep's runs never use, by model: no commander or battery flies a
sweep, the full model has no identified loops, the reduced one no sensors, estimator or
wind."""
WIND_KEYS = ("environment.wind", "environment.gust")
ARGS = {"uniform": "lo, hi", "normal": "mean, std"}
"""The distributions of a Monte Carlo, and what each takes."""


class SweepError(ValueError):
    """A sweep file that cannot be flown: one line naming the file, the line and the key."""


@dataclass(frozen=True)
class Run:
    """One flight of a sweep: its index, seed and the parameter values it changes."""

    index: int
    seed: int
    values: dict[str, Any]


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file."""

    name: str
    source: str
    mission: Mission
    mission_file: Path
    mission_text: str
    """The mission file as read and validated (what every task flies)."""
    model: str
    kind: str
    keys: tuple[str, ...]
    """The swept keys, in the file's order."""
    runs: tuple[Run, ...]
    repeats: int
    runs_per_task: int | None
    """Runs flown together in one task (None: chosen from the number of workers)."""
    warnings: tuple[str, ...] = ()
    """What is allowed but likely not meant (repeats that fly the same flight), one line
    each, naming the file and the line."""


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file (its mission file too)."""
    try:
        text = read_text(path, "sweep file")
    except ParamError as exc:
        raise SweepError(str(exc)) from None
    return parse_sweep(text, str(path))


def parse_sweep(text: str, source: str = "<sweep>") -> Sweep:
    """Validate sweep text; `source` names it in errors, and relative mission paths are
    taken from its directory."""
    data, fail = read_toml(text, source, SweepError)
    lines = TomlLines(text)  # for warnings, which name a line too
    for key in data:
        if key not in TOP_KEYS:
            raise fail(None, key, f"unknown key (expected one of {', '.join(TOP_KEYS)})")
    kinds = [k for k in KINDS if k in data]
    if len(kinds) != 1:
        raise fail(
            None, None, f"one of [grid], [list] or [monte_carlo] is needed, not {len(kinds)}"
        )
    kind = kinds[0]
    mission_file = _mission_path(data, source, fail)
    try:
        mission_text = read_text(mission_file, "mission file")
        mission = parse_mission(mission_text, str(mission_file))
    except (ParamError, MissionError) as exc:
        raise fail(None, "mission", str(exc)) from None
    from groundstation.sweep.params import with_mission_params  # noqa: PLC0415
    from sim.params import SimParams  # noqa: PLC0415

    try:  # the names, types and bounds, as the simulated vehicle checks them
        with_mission_params(SimParams(), mission.params)
    except ParamError as exc:
        raise fail(None, "mission", f"{mission_file}: {exc}") from None
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise fail(None, "name", "must be a non-empty string")
    model = data.get("model", mission.vehicle.model)
    if model not in MODELS:
        raise fail(None, "model", f"must be one of {', '.join(MODELS)}, not {model!r}")
    seed = _integer(data, "seed", mission.vehicle.seed, 0, 2**31 - 1, fail)
    repeats = _integer(data, "repeats", 1, 1, MAX_RUNS, fail)
    per_task = (
        _integer(data, "runs_per_task", 1, 1, MAX_PER_TASK, fail)
        if "runs_per_task" in data
        else None
    )
    table = data[kind]
    if not isinstance(table, dict):
        raise fail(None, kind, "must be a table")
    points = _points(kind, table, seed, lambda key, msg: fail(kind, key, msg))
    if len(points) * repeats > MAX_RUNS:
        raise fail(None, "repeats", f"{len(points) * repeats} runs: at most {MAX_RUNS}")
    runs = tuple(
        Run(i * repeats + r, seed + i * repeats + r, point)
        for i, point in enumerate(points)
        for r in range(repeats)
    )
    keys = tuple(k for k in table if not (kind == "monte_carlo" and k == "runs"))
    _check_keys(keys, points, model, mission, lambda key, m: fail(kind, key, m))
    same = _noiseless(points, model, mission) if repeats > 1 else 0
    warnings = (
        () if not same else (_same_flights(source, lines, same, len(points), model, repeats),)
    )
    return Sweep(
        name,
        source,
        mission,
        mission_file,
        mission_text,
        model,
        kind,
        keys,
        runs,
        repeats,
        per_task,
        warnings,
    )


def _same_flights(
    source: str, lines: TomlLines, same: int, points: int, model: str, repeats: int
) -> str:
    """The warning for repeats of `same` of the `points` that draw no random number."""
    what = "the reduced model" if model == "reduced" else "the full model with no noise or wind"
    where = f"{source}:{lines.find(None, 'repeats')}: repeats"
    if same == points:
        return (
            f"{where}: {what} draws no random number: each point's {repeats} repeats fly "
            "the same flight (identical rows); repeats = 1 gives the same results"
        )
    return (
        f"{where}: {same} of {points} points draw no random number ({what}): their "
        f"{repeats} repeats fly the same flight (identical rows)"
    )


def _noiseless(points: list[dict[str, Any]], model: str, mission: Mission) -> int:
    """How many of `points` fly without any random draw: the same flight for every seed."""
    from groundstation.sweep.params import noiseless, run_params  # noqa: PLC0415

    if model == "reduced":
        return len(points)  # (its parameters need not be made to know)
    return sum(noiseless(run_params(mission, point)[1], model) for point in points)


def _mission_path(data: dict[str, Any], source: str, fail: Any) -> Path:
    raw = data.get("mission")
    if not isinstance(raw, str) or not raw:
        raise fail(
            None, "mission" if "mission" in data else None, "'mission' (a mission file) is needed"
        )
    path = Path(raw)
    return path if path.is_absolute() else Path(source).parent / path


def _integer(data: dict[str, Any], key: str, default: int, lo: int, hi: int, fail: Any) -> int:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise fail(None, key, f"must be a whole number from {lo} to {hi}, not {value!r}")
    return value


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _values_of(key: str, raw: Any, fail: Any) -> list[Any]:
    """A grid axis: a list of values or {from, to, steps}."""
    if isinstance(raw, list):
        if not raw:
            raise fail(key, "needs at least one value")
        return raw
    if isinstance(raw, dict) and set(raw) == {"from", "to", "steps"}:
        lo, hi, steps = raw["from"], raw["to"], raw["steps"]
        if not (_number(lo) and _number(hi) and math.isfinite(hi - lo)):
            raise fail(key, "'from' and 'to' must be finite numbers, and so their difference")
        if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= MAX_RUNS:
            raise fail(key, f"'steps' must be a whole number from 1 to {MAX_RUNS}")
        return [float(v) for v in np.linspace(lo, hi, steps)]
    if isinstance(raw, dict) and "." not in key:
        raise fail(key, f'is a table: write the key in quotes, "{key}.{next(iter(raw), "")}" = ...')
    raise fail(key, "must be a list of values or {from = ..., to = ..., steps = ...}")


def _points(kind: str, table: dict[str, Any], seed: int, fail: Any) -> list[dict[str, Any]]:
    if kind == "grid":
        axes = {key: _values_of(key, raw, fail) for key, raw in table.items()}
        if not axes:
            raise fail(None, "needs at least one key")
        combos = math.prod(len(v) for v in axes.values())
        if combos > MAX_RUNS:
            raise fail(None, f"{combos} combinations: at most {MAX_RUNS}")
        return [dict(zip(axes, combo, strict=True)) for combo in itertools.product(*axes.values())]
    if kind == "list":
        columns = {key: _values_of(key, raw, fail) for key, raw in table.items()}
        if not columns:
            raise fail(None, "needs at least one key")
        lengths = {len(v) for v in columns.values()}
        if len(lengths) != 1:
            first = next(iter(columns))
            for key, col in columns.items():
                if len(col) != len(columns[first]):
                    raise fail(key, f"{len(col)} values, but '{first}' has {len(columns[first])}")
        n = lengths.pop()
        return [{key: col[i] for key, col in columns.items()} for i in range(n)]
    return _monte_carlo(table, seed, fail)


def _monte_carlo(table: dict[str, Any], seed: int, fail: Any) -> list[dict[str, Any]]:
    runs = table.get("runs")
    if isinstance(runs, bool) or not isinstance(runs, int) or not 1 <= runs <= MAX_RUNS:
        raise fail("runs", f"'runs' must be a whole number from 1 to {MAX_RUNS}")
    rng = np.random.default_rng(np.random.SeedSequence(seed))  # the file's seed: its draws
    columns: dict[str, np.ndarray] = {}
    for key, raw in table.items():
        if key == "runs":
            continue
        if not (isinstance(raw, dict) and len(raw) == 1):
            raise fail(key, "must be {uniform = [lo, hi]} or {normal = [mean, std]}")
        ((law, args),) = raw.items()
        if law not in ARGS:
            raise fail(key, f"unknown distribution '{law}' (uniform or normal)")
        if not (isinstance(args, list) and len(args) == 2 and all(_number(a) for a in args)):
            raise fail(
                key,
                f"{law} takes two finite numbers, [{ARGS[law]}]",
            )
        a, b = float(args[0]), float(args[1])
        if law == "uniform" and not (a <= b and math.isfinite(b - a)):
            raise fail(key, f"uniform needs lo <= hi, a finite range apart, not [{a:g}, {b:g}]")
        if law == "normal" and not b >= 0:
            raise fail(key, f"normal needs std >= 0, not {b:g}")
        columns[key] = rng.uniform(a, b, runs) if law == "uniform" else rng.normal(a, b, runs)
    if not columns:
        raise fail(None, "needs at least one key besides 'runs'")
    return [{key: float(col[i]) for key, col in columns.items()} for i in range(runs)]


def _check_keys(
    keys: tuple[str, ...], points: list[dict[str, Any]], model: str, mission: Mission, fail: Any
) -> None:
    """Each key is used by the runs, each of its values in bounds, each point as a whole."""
    for key in keys:
        if key.startswith(IDLE_KEYS[model]):
            raise fail(key, f"the {model} model's runs do not use it: it would change nothing")
        if key.startswith(WIND_KEYS) and not mission.vehicle.wind:
            raise fail(key, f"{mission.source} flies without wind: it would change nothing")
        refused = _refused([{key: p[key]} for p in points])
        if refused:
            raise fail(key, str(refused[1]))
    # and each point as a whole: some bounds tie two fields (idle below top speed)
    refused = _refused(points)
    if refused:
        point, exc = refused
        raise fail(keys[0], f"{exc} (with {', '.join(f'{k} = {v!r}' for k, v in point.items())})")


def _refused(values: list[dict[str, Any]]) -> tuple[dict[str, Any], ParamError] | None:
    """The first of `values` (each distinct one tried once) that the parameters refuse,
    with why; None if all are accepted."""
    from groundstation.sweep.params import check_values  # noqa: PLC0415 (loads sim.params)

    seen: set[str] = set()
    for item in values:
        if repr(item) in seen:
            continue
        seen.add(repr(item))
        try:
            check_values(item)
        except ParamError as exc:
            return item, exc
    return None
