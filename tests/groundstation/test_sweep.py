"""Sweep files, the runs they make, and flying them here or on a Dask cluster."""

from __future__ import annotations

import csv
import dataclasses
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from distributed import Client, LocalCluster

from groundstation.analysis.flight_data import load_flight
from groundstation.analysis.report import analyse
from groundstation.cli import main
from groundstation.sweep import results, runner
from groundstation.sweep.flight import Task, fly_recorded, fly_task
from groundstation.sweep.spec import SweepError, load_sweep, parse_sweep

ROOT = Path(__file__).resolve().parents[2]
SMOKE = ROOT / "missions" / "smoke.toml"


def sweep_text(body: str, mission: Path = SMOKE) -> str:
    return f'name = "t"\nmission = "{mission}"\n{body}'


def test_a_grid_flies_every_combination_with_its_own_seeds():
    s = parse_sweep(
        sweep_text(
            'repeats = 2\nseed = 7\n[grid]\n"controller.vel_p" = [0.2, 0.3]\n'
            '"vehicle.payload_mass" = {from = 0.0, to = 0.2, steps = 3}\n'
        )
    )
    assert len(s.runs) == 2 * 3 * 2
    assert [r.seed for r in s.runs] == list(range(7, 19))
    points = {(r.values["controller.vel_p"], r.values["vehicle.payload_mass"]) for r in s.runs}
    assert points == {(p, m) for p in (0.2, 0.3) for m in (0.0, 0.1, 0.2)}
    assert s.keys == ("controller.vel_p", "vehicle.payload_mass")


def test_a_monte_carlo_is_the_same_draw_every_time_for_its_seed():
    body = '[monte_carlo]\nruns = 50\n"vehicle.mass" = {normal = [0.5, 0.02]}\n'
    a, b = parse_sweep(sweep_text(body)), parse_sweep(sweep_text(body))
    masses = [r.values["vehicle.mass"] for r in a.runs]
    assert masses == [r.values["vehicle.mass"] for r in b.runs]
    other = parse_sweep(sweep_text("seed = 99\n" + body))
    assert masses != [r.values["vehicle.mass"] for r in other.runs]
    assert len(set(masses)) == 50 and 0.45 < sum(masses) / 50 < 0.55


def test_the_example_sweeps_are_valid():
    files = sorted((ROOT / "sweeps").glob("*.toml"))
    assert len(files) >= 3
    for path in files:
        assert load_sweep(path).runs


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        ('[grid]\n"controller.vel_p" = [0.2, -1]\n', ":4: grid.controller.vel_p: controller"),
        ('[grid]\n"controller.vel_pp" = [0.2]\n', "did you mean 'vel_p'"),
        ('[grid]\n"mass" = [0.2]\n', ":4: grid.mass: unknown key 'mass'"),
        ('[grid]\n"vehicle.mass" = []\n', "needs at least one value"),
        (
            '[list]\n"vehicle.mass" = [0.5, 0.6]\n"vehicle.payload_mass" = [0.1]\n',
            ":5: list.vehicle.payload_mass: 1 values",
        ),
        ('[monte_carlo]\n"vehicle.mass" = {uniform = [0.4, 0.6]}\n', "'runs' must be"),
        ('[monte_carlo]\nruns = 3\n"vehicle.mass" = {uniform = [0.6, 0.4]}\n', "lo <= hi"),
        ('[monte_carlo]\nruns = 3\n"vehicle.mass" = {gamma = [1, 2]}\n', "unknown distribution"),
        ('repeats = 0\n[grid]\n"vehicle.mass" = [0.5]\n', ":3: repeats: must be"),
        ('[grid]\n"vehicle.mass" = [0.5]\n[list]\n"vehicle.mass" = [0.5]\n', "not 2"),
        ('color = "red"\n[grid]\n"vehicle.mass" = [0.5]\n', ":3: color: unknown key"),
        ('[grid]\n"vehicle.mass" = {from = 0, to = inf, steps = 2}\n', "finite numbers"),
        ("[grid]\ncontroller.vel_p = [0.2]\n", 'write the key in quotes, "controller.vel_p"'),
        ('[grid\n"vehicle.mass" = [0.5]\n', ":3: not valid TOML"),
        ('[grid]\n"battery.capacity" = [2000]\n', "do not use it: it would change nothing"),
        ('[grid]\n"reduced.speed_gain" = [5]\n', "full model's runs do not use it"),
        (
            'model = "reduced"\n[grid]\n"environment.gust_std" = [0.5]\n',
            "reduced model's runs do not use it",
        ),
        (
            '[grid]\n"vehicle.rotor_speed_idle" = [400, 500]\n"vehicle.rotor_speed_max" = [480]\n',
            ":4: grid.vehicle.rotor_speed_idle: vehicle.rotor_speed_idle = 500.0: must be below",
        ),
        ('runs_per_task = 101\n[grid]\n"vehicle.mass" = [0.5]\n', ":3: runs_per_task: must be"),
        ("[grid]\nruns = [1, 2]\n", ":4: grid.runs: unknown key 'runs'"),  # a key of monte_carlo
        (
            '[monte_carlo]\nruns = 2\n"vehicle.mass" = {uniform = [-1e308, 1e308]}\n',
            "a finite range apart",  # hi - lo overflows: refused, not drawn from
        ),
        (
            '[grid]\n"vehicle.mass" = {from = -1e308, to = 1e308, steps = 3}\n',
            "and so their difference",  # to - from overflows: refused, not spaced
        ),
    ],
)
def test_a_bad_sweep_file_is_one_line_naming_line_and_key(body: str, expected: str):
    with pytest.raises(SweepError) as err:
        parse_sweep(sweep_text(body), "bad.toml")
    message = str(err.value)
    assert message.startswith("bad.toml") and "\n" not in message
    assert expected in message, message


def test_a_missing_mission_file_is_named(tmp_path: Path):
    with pytest.raises(SweepError, match=r"mission: .*nowhere\.toml"):
        parse_sweep(sweep_text('[grid]\n"vehicle.mass" = [0.5]\n', tmp_path / "nowhere.toml"))


def test_the_command_line_refuses_bad_files_and_unreachable_schedulers(
    tmp_path, capsys, monkeypatch
):
    bad = tmp_path / "bad.toml"
    bad.write_text(sweep_text('[grid]\n"vehicle.mass" = [0.5, 99]\n'))
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"groundstation sweep: {bad}:4: grid.vehicle.mass: ") and "\n" not in err
    good = tmp_path / "good.toml"
    good.write_text(sweep_text('[grid]\n"vehicle.mass" = [0.5]\n'))
    monkeypatch.setattr(runner, "CONNECT_TIMEOUT", 0.5)
    status = main(["sweep", str(good), "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path)])
    assert status == 3
    err = capsys.readouterr().err.strip()
    assert err.startswith("groundstation sweep: --scheduler tcp://127.0.0.1:9: cannot reach")


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    """A 2 x 2 grid over the smoke mission, one run per task (so tasks finish out of order)."""
    path = tmp_path_factory.mktemp("sweep") / "small.toml"
    path.write_text(
        sweep_text(
            'runs_per_task = 1\n[grid]\n"controller.vel_p" = [0.12, 0.24]\n'
            '"environment.gust_std" = [0.0, 0.6]\n'
        )
    )
    return path


@pytest.fixture(scope="module")
def flown_here(small: Path) -> list[dict]:
    sweep = load_sweep(small)
    return runner.run_local(runner.tasks_of(sweep, 1), 1, lambda n: None)


def test_a_sweep_judges_each_run_by_the_missions_checks(flown_here: list[dict]):
    assert [r["run"] for r in flown_here] == [0, 1, 2, 3]
    for row in flown_here:
        assert {"out.steady_error", "out.overshoot", "out.delay", "back.steady_error"} <= set(row)
        passed = all(
            row[k] <= limit
            for k, limit in {
                "out.steady_error": 0.3,
                "out.overshoot": 25,
                "out.delay": 3,
                "back.steady_error": 0.3,
            }.items()
        )
        assert row["passed"] == passed
    # the paper's speed gain flies the smoke mission; half of it gives a slower, larger error
    assert flown_here[2]["passed"] and flown_here[2]["max_error"] < 1.0
    assert flown_here[0]["rms_error"] > flown_here[2]["rms_error"]


def test_the_same_runs_on_two_processes_give_the_same_rows(small: Path, flown_here):
    sweep = load_sweep(small)
    seen: list[int] = []
    rows = runner.run_local(runner.tasks_of(sweep, 2), 2, seen.append)
    assert rows == flown_here and sum(seen) == 4


def test_the_same_runs_on_a_dask_cluster_give_the_same_rows(small: Path, flown_here):
    sweep = load_sweep(small)
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        assert runner.cluster_slots(client) == 2
        rows = runner.run_on_cluster(runner.tasks_of(sweep, 2), client, lambda n: None)
    assert rows == flown_here


def test_a_batch_task_equals_its_runs_flown_one_at_a_time(small: Path, flown_here):
    (together,) = runner.tasks_of(dataclasses.replace(load_sweep(small), runs_per_task=4), 1)
    assert fly_task(together) == flown_here


def test_the_command_writes_the_tables_the_plot_and_the_kept_runs_logs(
    small: Path, tmp_path: Path, capsys, flown_here
):
    out = tmp_path / "out"
    assert main(["sweep", str(small), "--out", str(out), "--workers", "1", "--keep", "2"]) == 0
    printed = capsys.readouterr().out
    assert "4 runs of smoke" in printed and "passed " in printed and "worst run: " in printed
    worst = max(flown_here, key=lambda r: r["max_error"])
    logs = {
        int(line.split()[1][:-1]): Path(line.split()[2])
        for line in printed.splitlines()
        if line.startswith("run ")
    }
    assert set(logs) == {worst["run"], 2}
    mission = load_sweep(small).mission
    for index, tlog in logs.items():  # the log holds the run's samples, where report finds them
        data = load_flight(tlog)
        summary = json.loads(tlog.with_name("summary.json").read_text())
        t = data.pos.t - (summary["path_start_unix"] - data.start_unix)
        flown = (t >= 0) & (t <= mission.duration)
        ref = np.array([mission.path.sample(x).pos for x in t[flown]])
        pos = data.pos.v[flown] - summary["home_enu"]
        error = np.linalg.norm(pos[:, :2] - ref[:, :2], axis=1).max()
        assert error == pytest.approx(flown_here[index]["max_error"], abs=1e-5)
        (report,) = analyse([tlog])
        assert report.segments_from == "mission 'smoke', path start recorded"
        assert [c.check for c in report.checks] == [c["check"] for c in summary["checks"]]
    with (out / "runs.csv").open() as f:
        table = list(csv.DictReader(f))
    assert [int(r["run"]) for r in table] == [0, 1, 2, 3]
    parquet = pq.read_table(out / "runs.parquet").to_pylist()
    assert [r["max_error"] for r in parquet] == [float(r["max_error"]) for r in table]
    assert (out / "max_error.png").stat().st_size > 10_000
    before = (out / "runs.csv").read_bytes()
    assert main(["sweep", str(small), "--out", str(out), "--workers", "1"]) == 2  # not again
    assert "holds an earlier sweep" in capsys.readouterr().err
    assert (out / "runs.csv").read_bytes() == before


def pool_workers(pid: int) -> list[int]:
    """The process pool's workers among the children of process `pid` that are up: each
    has run the pool's initializer, which ignores SIGINT (Ctrl-C is the parent's to take).
    Read from Linux's /proc."""
    sigint = 1 << (signal.SIGINT - 1)
    up = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        for child in (task / "children").read_text().split():
            try:
                command = Path(f"/proc/{child}/cmdline").read_bytes()
                status = Path(f"/proc/{child}/status").read_text()
            except OSError:
                continue  # gone meanwhile
            fields = dict(ln.split(":", 1) for ln in status.splitlines() if ":" in ln)
            ignored = int(fields["SigIgn"], 16)
            if b"--multiprocessing-fork" in command and ignored & sigint:
                up.append(int(child))
    return up


def wait_for_pool(pid: int, workers: int, patience: float = 60.0) -> None:
    """Wait until process `pid` has `workers` pool workers up."""
    end = time.monotonic() + patience
    while len(pool_workers(pid)) < workers:
        if time.monotonic() > end:
            raise AssertionError(f"{workers} pool workers: not up within {patience:g} s")
        time.sleep(0.05)


def test_ctrl_c_stops_the_workers_with_one_line(tmp_path: Path):
    path = tmp_path / "long.toml"
    path.write_text(
        sweep_text(
            'runs_per_task = 1\n[grid]\n"controller.vel_p" = {from = 0.2, to = 0.3, steps = 400}\n'
        )
    )
    proc = subprocess.Popen(
        [sys.executable, "-m", "groundstation", "sweep", str(path), "--workers", "2"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    assert "400 runs in 400 tasks" in proc.stdout.readline()
    wait_for_pool(proc.pid, 2)  # up: Ctrl-C comes while the runs (15 s or more) go on
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == "groundstation sweep: interrupted; nothing written"
    assert not list(tmp_path.rglob("runs.csv"))


def with_params(tmp_path: Path, params: str) -> Path:
    """The smoke mission with a [params] table."""
    path = tmp_path / "smoke_params.toml"
    path.write_text(SMOKE.read_text().replace("[[segment]]", f"[params]\n{params}\n[[segment]]", 1))
    return path


def test_a_missions_params_are_the_sweeps_starting_point(tmp_path: Path):
    # HB_VEL_P in the mission flies as controller.vel_p would: the same rows, seed for seed
    mission = with_params(tmp_path, "HB_VEL_P = 0.12")
    by_mission = parse_sweep(sweep_text('[grid]\n"vehicle.mass" = [0.5]\n', mission), "a.toml")
    by_key = parse_sweep(
        sweep_text('[grid]\n"vehicle.mass" = [0.5]\n"controller.vel_p" = [0.12]\n'), "b.toml"
    )
    plain = parse_sweep(sweep_text('[grid]\n"vehicle.mass" = [0.5]\n'), "c.toml")
    rows = [fly_task(runner.tasks_of(s, 1)[0])[0] for s in (by_mission, by_key, plain)]
    assert rows[0]["max_error"] == rows[1]["max_error"] != rows[2]["max_error"]


def test_a_sweep_refuses_a_mission_param_the_simulator_lacks(tmp_path: Path):
    mission = with_params(tmp_path, "HB_NO_SUCH = 1")
    with pytest.raises(SweepError) as err:
        parse_sweep(sweep_text('[grid]\n"vehicle.mass" = [0.5]\n', mission), "bad.toml")
    message = str(err.value)
    assert "\n" not in message and message.startswith("bad.toml")
    assert "params.HB_NO_SUCH: the simulated vehicle has no such parameter" in message


def test_a_kept_run_flies_as_it_did_in_its_batch(small: Path, flown_here):
    sweep = load_sweep(small)
    task = Task(sweep.mission_text, str(sweep.mission_file), sweep.model, (sweep.runs[3],))
    row, record = fly_recorded(task)
    assert row == flown_here[3]
    assert record.t[0] < 1.0 < record.climbed < record.start < record.t[-1]
    assert len(record.t) == len(record.pos) == len(record.euler)


def test_a_run_that_cannot_take_off_is_a_failed_row(tmp_path: Path, capsys):
    path = tmp_path / "slow.toml"
    path.write_text(sweep_text('[list]\n"controller.vel_z_max_up" = [0.05]\n'))
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "1 of 1 runs did not fly the path (run 0: no take-off to the mission height" in printed
    assert "worst run" not in printed and "\nrun 0:" not in printed  # nothing flown to keep
    (row,) = csv.DictReader((tmp_path / "o" / "runs.csv").open())
    assert row["passed"] == "False" and row["max_error"] == "nan"


def test_repeats_of_a_run_without_noise_are_warned(tmp_path: Path, capsys):
    body = 'repeats = 2\n[grid]\n"vehicle.mass" = [0.5]\n'
    assert parse_sweep(sweep_text(body)).warnings == ()  # noise and wind: repeats differ
    reduced = parse_sweep(sweep_text('model = "reduced"\n' + body), "r.toml")
    (warning,) = reduced.warnings
    assert warning.startswith("r.toml:4: repeats: the reduced model draws no random number")
    quiet = "\n".join(
        f'"{k}" = [false]'
        for k in (
            "sensors.imu_noise",
            "sensors.baro_noise",
            "sensors.mag_noise",
            "sensors.gps_noise",
        )
    )
    half = parse_sweep(sweep_text(f'{body}"environment.wind" = [true, false]\n{quiet}\n'))
    assert "1 of 2 points draw no random number" in half.warnings[0]
    path = tmp_path / "r.toml"
    path.write_text(sweep_text('model = "reduced"\n' + body))
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--keep", "9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith(f"groundstation sweep: warning: {path}:4: repeats: ")
    assert err[1] == "groundstation sweep: --keep 9: the sweep's runs are 0 to 1"


def test_a_vector_key_is_an_axis_of_the_plot_and_named_with_the_worst_run(
    tmp_path: Path, monkeypatch
):
    sweep = parse_sweep(
        sweep_text(
            '[grid]\n"environment.wind_mean" = [[0.0, 0.0, 0.0], [1.1, 0.0, 0.0]]\n'
            '"controller.vel_p" = [0.2, 0.3]\n'
        )
    )
    rows = [
        {"run": r.index, "seed": r.seed, "passed": True, "failure": "", "max_error": 0.1 * i}
        for i, r in enumerate(sweep.runs)
    ]
    text = results.summary(sweep, rows, 1.0)
    assert (
        "worst run: 3 (seed 4): environment.wind_mean = [1.1, 0, 0], controller.vel_p = 0.3" in text
    )
    drawn = []  # the heat map's axes: (positions, tick labels) each
    real = results._heat_map

    def heat_map(ax, fig, x, y, *rest):
        drawn.append((x, y))
        real(ax, fig, x, y, *rest)

    monkeypatch.setattr(results, "_heat_map", heat_map)
    assert results.plot(sweep, rows, tmp_path).stat().st_size > 10_000
    (((x, xl), (y, yl)),) = drawn
    assert xl == ["[0, 0, 0]", "[1.1, 0, 0]"] and x.tolist() == [0, 0, 1, 1]
    assert yl is None and y.tolist() == [0.2, 0.3, 0.2, 0.3]


# -- the plot at a glance ---------------------------------------------------------------
