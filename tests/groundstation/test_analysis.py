"""The paper's method as commands: `report`, `identify` and `tune` on logs flown in this run
(the simulator in fast mode) and on a committed log from another writer with known answers
(tests/data/make_synthetic_tlog.py), the fits on synthetic responses, the relay's analysis
on a loop with a known ultimate gain, and bad input."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from groundstation.analysis.flight_data import LogError, load_flight
from groundstation.analysis.flight_identification import TABLES, identify_log
from groundstation.analysis.identification import fit_fopdt, simulate_fopdt
from groundstation.analysis.report import analyse
from groundstation.flight.session import open_session
from groundstation.link.vehicle_link import CommandError
from groundstation.mission.schema import MissionError, parse_mission
from groundstation.trajectories import Excite
from groundstation.tune.plans import RelayPlan, SweepPlan, tune_mission
from groundstation.tune.results import analyse_sweep
from groundstation.tune.rules import (
    Decay,
    Gains,
    Oscillation,
    fit_p_loop,
    free_oscillation,
    next_sweep_gain,
    pid_from_rule,
    predicted_step,
    relay_oscillation,
    ultimate_from_sweep,
)
from groundstation.tune.runners import ExperimentRunner, RelayRunner, SweepRunner
from groundstation.tune.sources import Kicks
from sim.server import ServerConfig

ROOT = Path(__file__).resolve().parents[2]
SYNTHETIC = ROOT / "tests/data/synthetic_flight.tlog"


def groundstation(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "groundstation", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> Path:
    """The identification mission flown in fast mode: its flight directory."""
    logs = tmp_path_factory.mktemp("logs")
    done = groundstation(
        "fly", str(ROOT / "missions/identify_speed.toml"), "--speed", "max", "--log-dir", str(logs)
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return next(logs.glob("*/flight.tlog")).parent


# -- report ---------------------------------------------------------------------------------


def test_a_report_of_a_flight_agrees_with_the_flight(flown, tmp_path):
    out = tmp_path / "rep"
    done = groundstation("report", str(flown / "flight.tlog"), "--out", str(out), "--json")
    assert done.returncode == 0, done.stderr
    (report,) = json.loads(done.stdout)
    assert "path start recorded" in report["segments_from"]
    names = [s["name"] for s in report["segments"]]
    assert names == ["1:hover", "steps x", "3:hover", "steps y"]
    hover = report["segments"][0]
    assert hover["max_h"] < 0.3 and hover["steady_error"] < 0.15
    for name in ("altitude", "position", "speed", "attitude", "track", "error"):
        assert (out / f"{name}.png").stat().st_size > 10_000
    text = (out / "report.md").read_text()
    assert "| steps x | excite |" in text and "![track](track.png)" in text


def test_a_log_from_another_writer_is_cut_and_judged_from_its_setpoints():
    (r,) = analyse([SYNTHETIC])
    assert r.segments_from == "inferred from the setpoints"
    kinds = [m.kind for m in r.metrics]
    assert kinds == ["hold", "ramp", "hold", "step"]
    ramp, step = r.metrics[1], r.metrics[3]
    assert ramp.delay == pytest.approx(0.5, abs=0.03)  # the response is 0.5 s late
    assert ramp.max_h == pytest.approx(0.25, abs=0.01)  # 0.5 m/s for 0.5 s
    assert step.delay == pytest.approx(0.5, abs=0.11) and step.overshoot == pytest.approx(0.0)
    assert step.steady_error == pytest.approx(0.0, abs=1e-6)


def test_two_logs_overlay_and_a_log_cut_short_says_where_it_ends(flown, tmp_path):
    cut = tmp_path / "cut.tlog"
    data = (flown / "flight.tlog").read_bytes()
    cut.write_bytes(data[: len(data) // 2 + 7])  # mid-record, as a killed writer leaves it
    out = tmp_path / "rep"
    done = groundstation(
        "report", str(flown / "flight.tlog"), str(cut), "--mission",
        str(ROOT / "missions/identify_speed.toml"), "--out", str(out),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "cut short at" in done.stdout and "the log ends inside segment" in done.stdout
    assert (flown / "flight.tlog").read_bytes() == data  # the input is never written to


@pytest.mark.parametrize(
    ("content", "why"),
    [
        (b"", "empty"),
        (b"\x00" * 400, "not a tlog"),
        (None, "no such file"),
    ],
)
def test_bad_logs_are_one_line_and_exit_2(tmp_path, content, why):
    path = tmp_path / "log.tlog"
    if content is not None:
        path.write_bytes(content)
    for args in (("report", str(path)), ("identify", str(path), "--loop", "speed")):
        done = groundstation(*args, timeout=60)
        assert done.returncode == 2 and why in done.stderr, done.stderr
        assert done.stderr.strip().count("\n") == 0 and "Traceback" not in done.stderr


def test_a_log_without_what_an_analysis_needs_says_what(tmp_path):
    only_heartbeats = b"".join(
        r for r in _records(SYNTHETIC) if r[8 + 7 : 8 + 10] == b"\x00\x00\x00"
    )  # HEARTBEAT is message 0
    path = tmp_path / "hb.tlog"
    path.write_bytes(only_heartbeats)
    with pytest.raises(LogError, match="no position"):
        analyse([path])
    with pytest.raises(LogError, match="no rate setpoints"):
        identify_log(SYNTHETIC, "rate", k_rp=10.0)


@pytest.mark.parametrize("summary", ["null", "[1, 2, 3]", "shape"])
def test_a_summary_of_another_shape_is_the_log_alone(flown, tmp_path, summary):
    shutil.copy(flown / "flight.tlog", tmp_path / "flight.tlog")
    if summary == "shape":  # ours, with a home that is not three numbers
        ours = json.loads((flown / "summary.json").read_text())
        summary = json.dumps(ours | {"home_enu": ["a", "b", "c"]})
    (tmp_path / "summary.json").write_text(summary)
    for args in (("report", "--out", str(tmp_path / "rep")), ("identify", "--loop", "speed")):
        done = groundstation(args[0], str(tmp_path / "flight.tlog"), *args[1:], timeout=60)
        assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr


def test_a_logs_mission_that_a_later_rule_refuses_is_the_log_alone(flown, tmp_path):
    # a log from before a rule its mission breaks (here a name over 64 characters) still
    # reports, from its setpoints, and says why
    shutil.copy(flown / "flight.tlog", tmp_path / "flight.tlog")
    ours = json.loads((flown / "summary.json").read_text())
    text = ours["mission_text"].replace('name = "identify_speed"', f'name = "{"x" * 100}"')
    (tmp_path / "summary.json").write_text(json.dumps(ours | {"mission_text": text}))
    done = groundstation("report", str(tmp_path / "flight.tlog"), "--json", timeout=60)
    assert done.returncode == 0, done.stderr
    (report,) = json.loads(done.stdout)
    assert report["segments_from"].startswith("inferred from the setpoints (the log's mission")


def test_a_log_cut_as_offboard_begins_reports_no_segment_without_a_traceback(flown, tmp_path):
    data = load_flight(flown / "flight.tlog")
    begins = data.start_unix + data.offboard_spans()[0][0]
    # up to the first heartbeat in OFFBOARD: an offboard stretch of no length, no segment
    kept = [r for r in _records(flown / "flight.tlog") if int.from_bytes(r[:8]) * 1e-6 <= begins]
    cut = tmp_path / "flight.tlog"
    cut.write_bytes(b"".join(kept))
    done = groundstation("report", str(cut), "--out", str(tmp_path / "rep"), timeout=60)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    assert "segment" in done.stdout


def _records(path: Path) -> list[bytes]:
    data, out, i = path.read_bytes(), [], 0
    while i < len(data):
        n = data[i + 9] + 12 + 8  # MAVLink 2: payload + header and CRC, + the time stamp
        out.append(data[i : i + n])
        i += n
    return out


# -- identify -------------------------------------------------------------------------------


def test_a_known_fopdt_is_recovered_with_intervals_that_hold_it():
    """Over 20 noisy experiments the 95 % intervals hold the truth about 19 times."""
    true = (12.0, 1.5, 0.6)
    held = np.zeros(3)
    for seed in range(20):
        rng = np.random.default_rng(seed)
        t = np.arange(0.0, 60.0, 0.1)
        u = np.repeat(rng.choice([-0.1, 0.0, 0.1], size=len(t) // 50 + 1), 50)[: len(t)] + 0.02
        y = simulate_fopdt(t, u - 0.02, *true) + rng.normal(0.0, 0.02, len(t))
        f = fit_fopdt(t, u, y, trim=True)  # with a trim to find (wind)
        held += [
            abs(v - x) <= c for v, x, c in zip((f.gain, f.tau, f.delay), true, f.ci, strict=True)
        ]
        assert max(c / x for c, x in zip(f.ci, true, strict=True)) < 0.05
        assert f.fit_percent > 90
    assert np.all(held >= 17), held


def test_intervals_in_correlated_noise_hold_the_truth_and_are_not_inflated_twice():
    """Closed-loop residuals are strongly correlated (AR(1), r = 0.95 here): the intervals
    widen by the effective sample count once. Counted twice, the gain's was 6x as wide."""
    true = (12.0, 1.5, 0.6)
    held, widths = np.zeros(3), []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        t = np.arange(0.0, 60.0, 0.02)
        u = np.repeat(rng.choice([-0.1, 0.0, 0.1], size=len(t) // 250 + 1), 250)[: len(t)]
        noise = np.zeros(len(t))
        for i, w in enumerate(rng.normal(0.0, 0.02, len(t))[1:], start=1):
            noise[i] = 0.95 * noise[i - 1] + w
        f = fit_fopdt(t, u, simulate_fopdt(t, u, *true) + noise)
        fitted = (f.gain, f.tau, f.delay)
        held += [abs(v - x) <= c for v, x, c in zip(fitted, true, f.ci, strict=True)]
        widths.append([c / x for c, x in zip(f.ci, true, strict=True)])
    assert np.all(held >= 18), held
    assert np.median(widths, axis=0)[0] < 0.06, np.median(widths, axis=0)


def test_identify_recovers_the_synthetic_logs_model():
    (row,) = identify_log(SYNTHETIC, "speed")
    assert row.axis == "x"
    assert row.params["gain"] == pytest.approx(12.0, rel=1e-3)
    assert row.params["tau"] == pytest.approx(1.5, rel=1e-3)
    assert row.params["delay"] == pytest.approx(0.6, abs=1e-3)


def test_the_simulated_vehicle_identifies_inside_table_ii(flown):
    done = groundstation("identify", str(flown / "flight.tlog"), "--loop", "speed", "--json")
    assert done.returncode == 0, done.stderr
    rows = json.loads(done.stdout)
    assert [r["axis"] for r in rows] == ["x", "y"]  # each excite segment's own axis
    for r in rows:
        for name, (lo, hi) in TABLES["speed"].items():
            assert lo <= r["params"][name] <= hi, (name, r)
        print(f"identified {r['axis']}: {r['params']}, fit {r['fit_percent']:.0f} %")


def test_a_chirp_identifies_inside_table_ii_with_a_fit_of_70_percent(tmp_path):
    # in the default wind and GPS noise (issue 10's target); the steps of identify_speed
    # fit 35-66 %, the gusts' share of the speed too large
    done = groundstation(
        "fly", str(ROOT / "missions/identify_speed_chirp.toml"), "--speed", "max",
        "--log-dir", str(tmp_path),
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    log = next(tmp_path.glob("*/flight.tlog"))
    done = groundstation("identify", str(log), "--loop", "speed", "--json")
    assert done.returncode == 0, done.stderr
    rows = json.loads(done.stdout)
    assert [r["axis"] for r in rows] == ["x", "y"]
    for r in rows:
        for name, (lo, hi) in TABLES["speed"].items():
            assert lo <= r["params"][name] <= hi, (name, r)
        assert r["fit_percent"] >= 70.0, r


# -- tune -------------------------------------------------------------------------------------


def _relay_on_fopdt(k: float, tau: float, delay: float, d: float) -> tuple[np.ndarray, np.ndarray]:
    dt, n = 0.001, 60_000
    lag = round(delay / dt)
    u = np.zeros(n + lag)
    y = np.zeros(n)
    out = 0.0
    for i in range(n):
        u[i + lag] = -d if out > 0 else d
        out += dt / tau * (k * u[i] - out)
        y[i] = out
    return np.arange(n) * dt, y


def test_the_relay_finds_a_known_ultimate_gain_and_period():
    k, tau, delay = 11.7, 1.6, 0.7  # the paper's mean STF (eq. 14)
    t, y = _relay_on_fopdt(k, tau, delay, d=0.05)
    osc = relay_oscillation(t, y, 0.05)
    # the exact ultimate point: atan(w tau) + w L = pi, K_cr = sqrt(1 + (w tau)^2) / k
    w = 2.0
    for _ in range(50):
        w -= (math.atan(w * tau) + w * delay - math.pi) / (tau / (1 + (w * tau) ** 2) + delay)
    assert osc.t_cr == pytest.approx(2 * math.pi / w, rel=0.05)
    # the describing function underestimates a delayed loop's ultimate gain (here by 16 %)
    assert osc.k_cr == pytest.approx(math.sqrt(1 + (w * tau) ** 2) / k, rel=0.20)
    assert osc.k_cr == pytest.approx(0.4, rel=0.25) and osc.t_cr == pytest.approx(2.5, rel=0.1)


def test_the_rules_and_the_predicted_step():
    osc = Oscillation(0.4, 2.5, 0.1, 10, 0.0)
    assert pid_from_rule("zn", osc) == Gains(0.24, 1.25, 0.3125)  # the paper's speed PID
    tl = pid_from_rule("tyreus-luyben", osc)
    assert tl.kp == pytest.approx(0.4 / 2.2) and tl.ti == pytest.approx(5.5)
    model = (11.7, 1.6, 0.7)
    simc = pid_from_rule("simc", model=model)
    gentle, zn = predicted_step(tl, model), predicted_step(pid_from_rule("zn", osc), model)
    assert gentle.overshoot < zn.overshoot and math.isfinite(zn.settling_time)
    assert predicted_step(simc, model).overshoot < 20
    with pytest.raises(ValueError, match="no sustained oscillation"):
        relay_oscillation(np.arange(100.0), np.zeros(100), 0.1)


def _ultimate_point(k: float, tau: float, delay: float) -> tuple[float, float]:
    """The exact (K_cr, T_cr) of a P loop on K e^(-L s) / (tau s + 1)."""
    w = 2.0
    for _ in range(50):
        w -= (math.atan(w * tau) + w * delay - math.pi) / (tau / (1 + (w * tau) ** 2) + delay)
    return math.sqrt(1 + (w * tau) ** 2) / k, 2 * math.pi / w


def _kicked_p_loop(gain: float, k: float, tau: float, delay: float):
    """A P loop on the FOPDT, kicked up and down as the sweep kicks, in a little noise:
    (the kicks, the response), every 0.02 s."""
    dt, lag, rng = 0.005, round(delay / 0.005), np.random.default_rng(1)
    kick, period, kicks = 0.3, 9.0, 4
    n = round(kicks * period / dt)
    t = np.arange(n) * dt
    u = np.zeros(n + lag)
    r = np.zeros(n)
    y = np.zeros(n)
    out = 0.0
    for i in range(n):
        k_i, phase = divmod(t[i], period)
        r[i] = kick * (-1.0 if int(k_i) % 2 else 1.0) if phase < 1.0 else 0.0
        u[i + lag] = gain * (r[i] - out)
        out += dt / tau * (k * u[i] - out) + 0.002 * rng.standard_normal()
        y[i] = out
    return r[::4], y[::4]


def _decay(gain: float, k: float, tau: float, delay: float) -> Decay:
    """The averaged free oscillation after the kicks, as the sweep fits it."""
    _, y = _kicked_p_loop(gain, k, tau, delay)
    free = [(-1.0 if j % 2 else 1.0) * y[j * 450 + 50 : (j + 1) * 450] for j in range(4)]
    return free_oscillation(np.arange(400) * 0.02, np.mean(free, axis=0), gain)


def test_a_damped_cosine_is_fitted_through_noise():
    t = np.arange(0.0, 8.0, 0.02)
    y = 0.5 * np.exp(-0.2 * t) * np.cos(2.5 * t + 0.4) + 0.03
    noisy = y + 0.02 * np.random.default_rng(0).standard_normal(len(t))
    d = free_oscillation(t, noisy, 0.3)
    assert d.rate == pytest.approx(-0.2, abs=0.03) and d.period == pytest.approx(
        2 * math.pi / 2.5, rel=0.02
    )
    assert d.amplitude == pytest.approx(0.5, rel=0.1) and d.gain == 0.3
    with pytest.raises(ValueError, match="no free oscillation"):
        free_oscillation(t, 0.3 * np.exp(-t), 0.3)  # a first-order decay has no cycle


def test_the_sweep_finds_a_known_ultimate_gain_and_period():
    k, tau, delay = 11.7, 1.6, 0.7  # the paper's mean STF (eq. 14): K_cr 0.36, T_cr 2.4 s
    k_exact, t_exact = _ultimate_point(k, tau, delay)
    decays = [_decay(0.15, k, tau, delay)]
    while decays[-1].rate < -0.15:
        gain = next_sweep_gain(decays, 1.2)
        assert gain < k_exact  # the sweep never goes past the ultimate gain
        decays.append(_decay(gain, k, tau, delay))
    osc = ultimate_from_sweep(decays)
    assert osc.k_cr == pytest.approx(k_exact, rel=0.05) and osc.t_cr == pytest.approx(
        t_exact, rel=0.05
    )
    assert osc.periods == len(decays) >= 3


@pytest.mark.parametrize("gains", [(0.15, 0.22, 0.3), (0.2, 0.25, 0.3, 0.34)])
def test_the_sweeps_model_is_fitted_through_its_kicks(gains):
    # the plant behind P loops at a few gains, from their kicks and responses alone: 1 s
    # kicks fix its delay and its gain at the loop's frequencies, K / tau, not K and tau
    # apart (a slow drift in the noise moves those)
    runs = [_kicked_p_loop(g, 11.7, 1.6, 0.7) for g in gains]
    (k, tau, delay), fit = fit_p_loop(list(gains), [r for r, _ in runs], [y for _, y in runs], 0.02)
    assert k / tau == pytest.approx(11.7 / 1.6, rel=0.05) and delay == pytest.approx(0.7, abs=0.05)
    assert fit > 75


def test_the_sweep_needs_a_rate_that_rises_with_the_gain():
    with pytest.raises(ValueError, match="two gains"):
        ultimate_from_sweep([Decay(0.2, -0.3, 2.5, 0.1)])
    with pytest.raises(ValueError, match="no ultimate gain in sight"):
        ultimate_from_sweep([Decay(0.2, -0.3, 2.5, 0.1), Decay(0.24, -0.4, 2.5, 0.1)])
    # a prediction it cannot make: the next gain is the last times the factor
    assert next_sweep_gain([Decay(0.2, -0.3, 2.5, 0.1)], 1.2) == pytest.approx(0.24)


def _tune_line(stdout: str, method: str) -> tuple[float, float]:
    line = next(x for x in stdout.splitlines() if x.startswith(f"{method}:"))
    print(line)
    return float(line.split()[2].rstrip(",")), float(line.split()[4])


def test_tune_finds_the_papers_speed_loop_and_applies_it(tmp_path):
    done = groundstation(
        "tune", "--loop", "speed", "--speed", "max", "--seed", "1", "--apply",
        "--log-dir", str(tmp_path),
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    k_cr, t_cr = _tune_line(done.stdout, "sweep")
    assert k_cr == pytest.approx(0.4, rel=0.25) and t_cr == pytest.approx(2.5, rel=0.25)
    assert "applied (read back): HB_VEL_P = " in done.stdout
    data = load_flight(next(tmp_path.glob("*/flight.tlog")))
    assert len(data.pos) > 1000  # the experiment is logged like any flight
    assert data.params["HB_VEL_P"] == pytest.approx(0.6 * k_cr, rel=1e-3)  # Z-N, applied


def test_the_sweep_puts_the_loops_gains_back(tmp_path):
    done = groundstation(
        "tune", "--loop", "speed", "--speed", "max", "--seed", "2", "--log-dir", str(tmp_path)
    )
    assert done.returncode == 0, done.stdout + done.stderr
    data = load_flight(next(tmp_path.glob("*/flight.tlog")))
    # the last values the vehicle reported: the paper's speed PID, not the sweep's P alone
    assert (data.params["HB_VEL_P"], data.params["HB_VEL_TI"]) == pytest.approx((0.24, 1.25))
    assert data.params["HB_VEL_TD"] == pytest.approx(0.31)


SWEPT = ("HB_VEL_P", "HB_VEL_TI", "HB_VEL_TD", "HB_VEL_IMAX")
OWN = pytest.approx([0.24, 1.25, 0.31, 12.0])
"""The speed loop's gains that the sweep changes, and their values before it."""


def _at_landing(runner) -> list:
    """Wraps the runner's landing: the swept gains as the vehicle has them when it begins."""
    seen = []
    land = runner._land

    def landing(*args) -> None:
        seen.append([runner.params.get(n) for n in SWEPT])
        land(*args)

    runner._land = landing
    return seen


def _fly_sweep(plan: SweepPlan):
    """The sweep flown on the simulated vehicle (seed 1): (runner, result, the swept gains at
    the landing)."""
    session = open_session(None, math.inf, sim=ServerConfig(seed=1))
    try:
        runner = _sweep_runner(session, plan)
        seen = _at_landing(runner)
        return runner, runner.run(), seen
    finally:
        session.close()


def test_a_diverging_sweep_is_aborted_with_its_gains_put_back_before_the_landing():
    # "diverges" past 4 kicks: 0.2 m/s, in the gusts
    runner, result, seen = _fly_sweep(SweepPlan("speed", "x", kick=0.05))
    assert result.outcome.value == "aborted" and "m/s at gain 0.2" in result.reason
    assert runner.kicks and runner.found is None and seen and seen[0] == OWN


def _watch_tilts(runner, mark) -> list:
    """Wraps the runner's watch: (mark(), the vehicle's tilt [rad]) at each step watched."""
    tilts = []
    watch = runner._watch

    def watched(*args) -> None:
        roll, pitch, _ = runner.link.telemetry.euler_enu
        tilts.append((mark(), math.acos(math.cos(roll) * math.cos(pitch))))
        watch(*args)

    runner._watch = watched
    return tilts


def _sweep_runner(session, plan: SweepPlan, rule: str = "zn", apply: bool = False) -> SweepRunner:
    return SweepRunner(tune_mission(plan, 1), session, lambda *a: None, plan, rule, apply)


def test_the_sweep_hands_the_loop_back_gently():
    # seed 4 swung to 26.7 degrees of tilt once the paper's PID was put back (the sweep's
    # own worst was 18): its integral had summed the P loop's steady error, and the PID
    # braked the ringing near K_cr; now the integral stays empty, the ringing dies out under
    # the loop's own K_p first, and the vehicle holds where it is
    session = open_session(None, math.inf, sim=ServerConfig(seed=4))
    try:
        runner = _sweep_runner(session, SweepPlan("speed", "x"))
        ctrl = session.vehicle.server.vehicle.ctrl[0]  # type: ignore[union-attr]
        integral, tilts = [], _watch_tilts(runner, runner.clock.now)
        seen = _at_landing(runner)
        put_back = runner._put_back

        def at_put_back() -> None:
            integral.append(ctrl["pid_vel"][:, 0].copy())
            put_back()

        runner._put_back = at_put_back  # type: ignore[method-assign]
        result = runner.run()
    finally:
        session.close()
    assert result.outcome.value == "completed" and runner.found is not None, result.reason
    assert np.all(integral[0] == 0.0) and seen[0] == OWN  # put back in the air
    swept = runner.kicks[-1].t0 + runner.plan.rung_time
    after = max(tilt for t, tilt in tilts if t > swept)
    during = max(tilt for t, tilt in tilts if t <= swept)
    assert math.degrees(after) < 16.0 and after < during, (after, during)


def test_a_first_gain_above_the_loops_own_is_refused_before_any_gain_changes():
    session = open_session(None, math.inf, sim=ServerConfig(seed=1))
    try:
        runner = _sweep_runner(session, SweepPlan("speed", "x", start=0.5))  # HB_VEL_P 0.24
        result = runner.run()
        gains = [session.params.get(n) for n in SWEPT]
        armed = session.link.telemetry.armed
    finally:
        session.close()
    assert result.outcome.value == "aborted" and runner.phase.value == "done" and not armed
    assert "above the loop's own HB_VEL_P (0.24)" in result.reason and not runner.kicks
    assert gains == OWN and result.flight_time < 5.0  # refused on the ground


def test_a_sweep_that_stops_far_below_its_ultimate_gain_is_no_result():
    # two gains, both still well damped: K_cr lies far beyond them
    stopped = SimpleNamespace(
        plan=SweepPlan("speed", "x"),
        decays=[Decay(0.2, -0.5, 2.5, 0.1), Decay(0.24, -0.45, 2.5, 0.1)],
        kicks=[],
    )
    with pytest.raises(ValueError, match=r"still dying out at 0\.45 1/s: a K_cr of 0\.60"):
        analyse_sweep(stopped)  # type: ignore[arg-type]


def test_a_gain_not_put_back_aborts_the_flight_and_applies_nothing(monkeypatch):
    session = open_session(None, math.inf, sim=ServerConfig(seed=1))
    try:
        runner = _sweep_runner(session, SweepPlan("speed", "x"), apply=True)
        seen, refused = _at_landing(runner), []
        set_param = runner.params.set

        def refusing(name, value, integer=False):
            if name == "HB_VEL_TI" and value == 1.25 and not refused:
                refused.append(name)
                raise CommandError("set HB_VEL_TI", None)  # as an unanswered set
            return set_param(name, value, integer)

        monkeypatch.setattr(runner.params, "set", refusing)
        result = runner.run()
        after = [session.params.get(n) for n in SWEPT]
    finally:
        session.close()
    assert result.outcome.value == "aborted", result.reason
    assert result.reason == "not put back: HB_VEL_TI, HB_VEL_IMAX (the sweep's values)"
    # landed on K_p alone, with an empty integral: the limit stays 0 under T_i 1e4
    assert seen[0] == pytest.approx([0.24, 1e4, 0.31, 0.0]) and not runner.applied
    assert after == OWN and not result.params_kept  # the runner put them back once landed


def test_the_sweep_gives_up_when_its_first_gain_barely_damps():
    # every oscillation "barely dies out"
    runner, result, seen = _fly_sweep(SweepPlan("speed", "x", stop_rate=10.0))
    assert result.outcome.value == "completed" and runner.found is None
    assert "at gain 0.2, the first whose oscillation was seen" in runner.problem
    assert len(runner.kicks) == 1 and seen[0] == OWN


def test_nothing_is_applied_after_the_operator_aborts():
    session = open_session(None, math.inf, sim=ServerConfig(seed=1))
    try:
        runner = _sweep_runner(session, SweepPlan("speed", "x"), apply=True)
        settle = runner._settle

        def settled(*args) -> None:
            settle(*args)
            runner.abort()  # Ctrl-C while the gains are worked out

        runner._settle = settled  # type: ignore[method-assign]
        result = runner.run()
        gains = [session.params.get(n) for n in SWEPT]
    finally:
        session.close()
    assert result.outcome.value == "aborted" and not runner.applied and gains == OWN


def test_no_gain_at_or_above_the_ultimate_is_applied():
    # SIMC works from the fitted model, which can be off: a K_p at K_cr is refused
    runner = SimpleNamespace(
        found=SimpleNamespace(
            gains={"simc": Gains(0.5, 2.0, 0.0)}, oscillation=Oscillation(0.4, 2.5, 0.1, 4, 0.0)
        ),
        apply=True,
        rule="simc",
        plan=SweepPlan("speed", "x"),
        applied={},
        refused="",
        params=SimpleNamespace(set=lambda *a: pytest.fail("a gain was set")),
        _check_abort=lambda: None,
    )
    ExperimentRunner._apply_gains(runner)  # type: ignore[arg-type]
    assert not runner.applied and runner.refused.startswith("not applied: simc's K_p 0.5")


def test_the_kicks_end_with_their_last_and_record_only_their_gain():
    plan = SweepPlan("speed", "x")
    tel = SimpleNamespace(vel_enu=np.zeros(3), pos_enu=np.zeros(3))
    kicks = Kicks(plan, SimpleNamespace(link=SimpleNamespace(telemetry=tel)), np.zeros(3), 0.0,
                  0.3, (0.0, 0.0))  # type: ignore[arg-type]  # fmt: skip
    times = np.arange(0.0, plan.rung_time + 20.0, 0.02)
    east = [kicks.setpoint(t).vel[0] for t in times]
    assert max(east) == pytest.approx(0.3) and min(east) == pytest.approx(-0.3)
    assert not any(east[i] for i in range(len(times)) if times[i] > plan.rung_time)
    assert kicks.t[-1] <= plan.rung_time and len(kicks.t) == len(kicks.kick)


def test_the_relay_ends_holding_where_the_vehicle_is():
    # on this seed the speed relay drifts 2.7 m: a hold back where it began, flown while the
    # gains are worked out (2-3 s in real time), tilted the vehicle past 20 degrees
    plan = RelayPlan("speed", "x")
    session = open_session(None, math.inf, sim=ServerConfig(seed=0))
    try:
        runner = RelayRunner(tune_mission(plan, 0), session, lambda *a: None, plan)
        holds: list = []
        tilts = _watch_tilts(runner, lambda: bool(holds))
        hold_here = runner._hold_here

        def held(*args):
            holds.append((hold_here(*args), runner.link.telemetry.pos_enu.copy()))
            return holds[-1][0]

        runner._hold_here = held  # type: ignore[method-assign]
        result = runner.run()
    finally:
        session.close()
    assert result.outcome.value == "completed" and runner.found is not None, result.reason
    (hand_back, here), start = holds[0], runner.relay.center  # type: ignore[union-attr]
    assert np.linalg.norm(hand_back.pos[:2] - here[:2]) < 0.05
    assert np.linalg.norm(here[:2] - start[:2]) > 2.0  # the drift it did not step back over
    after = max(t for late, t in tilts if late)
    assert after <= max(t for late, t in tilts if not late) and math.degrees(after) < 15.0


def test_the_relay_is_still_there_and_finds_less():
    done = groundstation(
        "tune", "--loop", "speed", "--method", "relay", "--speed", "max", "--seed", "0"
    )
    assert done.returncode == 0, done.stdout + done.stderr
    k_cr, t_cr = _tune_line(done.stdout, "relay")
    # its loop is closed over the link, whose round trip the vehicle's own loop does not
    # have: a lower gain at a longer period than the sweep's 0.38 at 2.5 s on this seed
    # (docs/analysis.md)
    assert 0.15 < k_cr < 0.33 and 2.6 < t_cr < 3.4


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (("--method", "relay", "--amplitude", "30"), "amplitude"),
        (("--amplitude", "5"), "--method relay"),  # the sweep has no amplitude
        (("--method", "relay", "--kick", "0.3"), "the sweep's"),
        (("--kick", "3"), "kick"),
        (("--start", "0"), "first gain"),
        (("--start", "1.5"), "within 0 and 1"),  # the paper's K_cr is 0.4
        (("--loop", "position", "--method", "sweep"), "speed loop"),
    ],
)
def test_tune_refuses_bad_plans_in_one_line(args, named):
    loop = () if "--loop" in args else ("--loop", "speed")
    done = groundstation("tune", *loop, *args, timeout=60)
    assert done.returncode == 2 and named in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr


# -- the excitation segment -------------------------------------------------------------------


@pytest.mark.parametrize("signal", ["steps", "doublet", "chirp"])
def test_an_excitation_starts_and_ends_at_rest_near_its_start(signal):
    e = Excite((1.0, 2.0, 3.0), "x", signal, 0.8, 2.0, 16.0)
    start, end = e.sample(0.0), e.sample(e.duration)
    assert np.allclose(start.vel, 0) and np.allclose(end.vel, 0)
    reach = 0.8 * 2.0 * (4 / math.pi if signal == "chirp" else 1.0)
    xs = np.array([e.sample(t).pos[0] for t in np.linspace(0, 16, 801)])
    assert np.all(np.abs(xs - 1.0) <= reach + 1e-9)
    if signal != "chirp":
        assert end.pos == pytest.approx(start.pos)


def test_a_bad_excitation_is_named_with_its_line():
    text = (
        (ROOT / "missions/identify_speed.toml")
        .read_text()
        .replace("amplitude = 0.5", "amplitude = 3.0", 1)
    )
    with pytest.raises(
        MissionError, match=r"m.toml:\d+: segment 2 \(excite\): amplitude: .* up to 1, not 3.0"
    ):
        parse_mission(text, "m.toml")


def test_the_synthetic_log_is_what_its_generator_writes(tmp_path):
    copy = tmp_path / "make_synthetic_tlog.py"
    shutil.copy(ROOT / "tests/data/make_synthetic_tlog.py", copy)
    subprocess.run([sys.executable, str(copy)], check=True, capture_output=True, timeout=60)
    assert (tmp_path / "synthetic_flight.tlog").read_bytes() == SYNTHETIC.read_bytes()
