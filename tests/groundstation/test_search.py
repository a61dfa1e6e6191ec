"""Search files, and the gain search: candidates flown as a sweep's tasks, judged by their
worst run, started from the mission's own gains, written for `sim --params`."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from groundstation.cli import main
from groundstation.sweep.flight import fly_task
from groundstation.sweep.runner import run_local, tasks_of
from groundstation.sweep.search import FAILED, best, judge, parse_search, search
from sim.params import SimParams

ROOT = Path(__file__).resolve().parents[2]
SMOKE = ROOT / "missions" / "smoke.toml"


@pytest.fixture
def two_vehicles(tmp_path: Path) -> Path:
    """A sweep of two of Table II's vehicles (rows 5 and 10) on the smoke mission."""
    path = tmp_path / "two.toml"
    path.write_text(
        f'name = "two"\nmission = "{SMOKE}"\nmodel = "reduced"\n[list]\n'
        '"reduced.speed_gain" = [6.13, 13.07]\n"reduced.speed_tau" = [0.63, 2.17]\n'
        '"reduced.speed_delay" = [0.84, 0.83]\n'
    )
    return path


def search_text(sweep: Path, gains: str, top: str = "generations = 1\npopulation = 3\n") -> str:
    return f'name = "s"\nsweep = "{sweep}"\n{top}[gains]\n{gains}'


GAINS = '"controller.vel_p" = [0.05, 1.0]\n"controller.pos_p" = [0.2, 2.0]\n'


@pytest.mark.parametrize(
    ("gains", "top", "expected"),
    [
        ('"controller.vel_q" = [0, 1]\n', "", "s.toml:4: gains.controller.vel_q: not a gain"),
        ('"reduced.speed_gain" = [1, 9]\n', "", "s.toml:4: gains.reduced.speed_gain: not a gain"),
        ('"controller.vel_p" = [0.5, 1.0]\n', "", "must hold the mission's own value 0.24"),
        ('"controller.vel_p" = [1.0, 0.1]\n', "", "must be [low, high], two numbers, low below"),
        ('"controller.vel_p" = [0.1, 99.0]\n', "", "gains.controller.vel_p: "),
        (GAINS, "generations = 0\n", "s.toml:3: generations: must be a whole number from 1"),
        (GAINS, "population = 1\n", "population: 1 x 2 keys: at least 5 candidates needed"),
        (GAINS, "speed = 3\n", "s.toml:3: speed: unknown key"),
    ],
)
def test_a_bad_search_file_is_one_line_naming_line_and_key(
    two_vehicles: Path, gains: str, top: str, expected: str
):
    with pytest.raises(ValueError, match=r"^.*") as caught:
        parse_search(search_text(two_vehicles, gains, top), str(two_vehicles.parent / "s.toml"))
    message = str(caught.value)
    assert expected in message and "\n" not in message, message


def test_a_gain_the_sweep_varies_cannot_be_searched(tmp_path: Path):
    sweep = tmp_path / "k.toml"
    sweep.write_text(f'mission = "{SMOKE}"\n[list]\n"controller.vel_p" = [0.2, 0.3]\n')
    with pytest.raises(ValueError, match=r"gains\.controller\.vel_p: the sweep k\.toml varies it"):
        parse_search(search_text(sweep, GAINS), str(tmp_path / "s.toml"))


def test_the_search_starts_from_the_missions_gains_and_keeps_the_best(two_vehicles: Path):
    spec = parse_search(search_text(two_vehicles, GAINS), str(two_vehicles.parent / "s.toml"))
    assert spec.start == (0.24, 0.7) and spec.candidates == 12
    said: list[int] = []
    flown = search(
        spec, lambda tasks: run_local(tasks, 1, lambda n: None), lambda g, c: said.append(g)
    )
    assert said == [0, 1] and len(flown) == 12
    # the first candidate is the mission's own gains, judged as its sweep flies them
    own = judge(0, spec.start, [r for t in tasks_of(spec.sweep, 1) for r in fly_task(t)])
    # (differential evolution scales it to its unit cube and back: 0.24 + 5e-17)
    assert flown[0].values == pytest.approx(spec.start, rel=1e-12)
    assert flown[0].worst == pytest.approx(own.worst, rel=1e-6)
    assert own.worst < FAILED and own.passed == sum(r["passed"] for r in flown[0].rows)
    found = best(flown)
    assert found.worst == min(c.worst for c in flown) <= own.worst
    assert all(lo <= v <= hi for v, (lo, hi) in zip(found.values, spec.bounds, strict=True))
    # the same seed, the same search
    again = search(spec, lambda tasks: run_local(tasks, 2, lambda n: None), lambda g, c: None)
    assert [(c.values, c.worst) for c in again] == [(c.values, c.worst) for c in flown]


def test_the_command_writes_gains_sim_reads_and_the_figures(
    two_vehicles: Path, tmp_path: Path, capsys
):
    path = tmp_path / "s.toml"
    path.write_text(search_text(two_vehicles, GAINS))
    assert main(["search", str(path), "--workers", "1", "--out", str(tmp_path / "out")]) == 0
    said = capsys.readouterr().out
    assert "the mission's own gains: worst" in said and "the best found:" in said
    summary = json.loads((tmp_path / "out" / "search.json").read_text())
    assert summary["candidates"] == 12 and summary["runs_per_candidate"] == 2
    assert summary["best"]["worst"] <= summary["own"]["worst"]
    gains = SimParams.load(tmp_path / "out" / "gains.toml").controller
    found = summary["best"]["values"]
    assert gains.vel_p == pytest.approx(found["controller.vel_p"], rel=1e-5)
    assert gains.pos_p == pytest.approx(found["controller.pos_p"], rel=1e-5)
    rows = (tmp_path / "out" / "candidates.csv").read_text().splitlines()
    assert rows[0] == "generation,controller.vel_p,controller.pos_p,worst,median,passed"
    assert len(rows) == 13
    # an earlier search is never overwritten; a bad file is one line, exit 2
    assert main(["search", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "holds an earlier search's search.json" in capsys.readouterr().err
    (tmp_path / "bad.toml").write_text(search_text(two_vehicles, '"controller.vel_q" = [0, 1]\n'))
    assert main(["search", str(tmp_path / "bad.toml")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("groundstation search: ") and "not a gain" in err and "\n" not in err


def test_the_shipped_search_and_its_result_are_valid():
    spec = parse_search(
        (ROOT / "searches" / "robust_gains.toml").read_text(),
        str(ROOT / "searches" / "robust_gains.toml"),
    )
    assert len(spec.sweep.runs) == 12 and spec.start == pytest.approx((0.24, 1.25, 0.31, 0.7))
    gains = SimParams.load(ROOT / "searches" / "robust_gains.params.toml").controller
    for key, (lo, hi) in zip(spec.keys, spec.bounds, strict=True):
        assert lo <= getattr(gains, key.partition(".")[2]) <= hi
