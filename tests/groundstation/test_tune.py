"""`tune` flown on the simulated vehicle: the sweep finds the paper's speed loop and applies
it, puts the loop's gains back (also when it diverges, gives up, is aborted or a gain is not
put back) and hands the loop back gently; its result persists (JSON, the summary, plots, a
parameter file that the simulator's and the mission's loaders read back); the relay ends
holding where the vehicle is and finds less; bad plans are refused in one line."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from common.param_schema import specs
from groundstation.analysis.flight_data import load_flight
from groundstation.flight.session import open_session
from groundstation.link.vehicle_link import CommandError
from groundstation.mission.schema import parse_mission
from groundstation.tune.param_file import SIM_KEYS
from groundstation.tune.plans import RelayPlan, SweepPlan, tune_mission
from groundstation.tune.runners import RelayRunner, SweepRunner
from sim.gains import ControllerGains
from sim.params import SimParams
from sim.server import ServerConfig
from tests.groundstation.analysis_helpers import ROOT, groundstation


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


def test_the_sweep_puts_the_loops_gains_back_and_its_result_persists(tmp_path):
    params = tmp_path / "gains.toml"
    done = groundstation(
        "tune", "--loop", "speed", "--speed", "max", "--seed", "2", "--log-dir", str(tmp_path),
        "--json", "--write-params", str(params),
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    log = next(tmp_path.glob("*/flight.tlog"))
    data = load_flight(log)
    # the last values the vehicle reported: the paper's speed PID, not the sweep's P alone
    assert (data.params["HB_VEL_P"], data.params["HB_VEL_TI"]) == pytest.approx((0.24, 1.25))
    assert data.params["HB_VEL_TD"] == pytest.approx(0.31)
    # --json on stdout alone, and the same in the flight's summary
    found = json.loads(done.stdout)
    summary = json.loads((log.parent / "summary.json").read_text())
    assert summary["experiment"] == found
    ultimate = found["ultimate"]
    assert 0 < ultimate["k_cr_sd"] < 0.3 * ultimate["k_cr"] and ultimate["t_cr_sd"] >= 0
    assert len(found["decays"]) >= 3 and set(found["gains"]) == {"zn", "tyreus-luyben", "simc"}
    for name in ("tune-decay", "tune-steps"):
        assert (log.parent / f"{name}.pdf").stat().st_size > 5_000
    # the file, read back by the simulator's loader and, as a mission's [params], by the
    # mission's
    zn = found["gains"]["zn"]
    gains = SimParams.load(params).controller
    assert (gains.vel_p, gains.vel_ti, gains.vel_td) == pytest.approx(
        (zn["kp"], zn["ti"], zn["td"]), rel=1e-5
    )
    lines = [x[2:] for x in params.read_text().splitlines() if x.startswith("# HB_")]
    text = (ROOT / "missions/smoke.toml").read_text()
    at = text.index("[[segment]]")
    mission = parse_mission(text[:at] + "[params]\n" + "\n".join(lines) + "\n" + text[at:], "m")
    assert mission.params == pytest.approx(
        {"HB_VEL_P": zn["kp"], "HB_VEL_TI": zn["ti"], "HB_VEL_TD": zn["td"]}, rel=1e-5
    )


def test_the_param_files_keys_are_the_simulators():
    sim_keys = {s.px4_name: name for name, s in specs(ControllerGains).items() if s.px4_name}
    assert {k: sim_keys[k] for k in SIM_KEYS} == SIM_KEYS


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


def test_the_relay_winds_down_before_it_hands_back():
    # on this seed the hold, taking over mid-swing from an estimate 0.3 s late, tilted the
    # vehicle to 21 degrees and the flight was aborted; wound down, the relay hands over a
    # vehicle nearly still
    plan = RelayPlan("speed", "x")
    session = open_session(None, math.inf, sim=ServerConfig(seed=5))
    try:
        runner = RelayRunner(tune_mission(plan, 0), session, lambda *a: None, plan)
        tilts = _watch_tilts(
            runner, lambda: getattr(runner.relay, "winding_down", None) is not None
        )
        result = runner.run()
    finally:
        session.close()
    assert result.outcome.value == "completed" and runner.found is not None, result.reason
    relay = runner.relay
    assert relay is not None and relay.winding_down is not None
    assert relay.t[-1] <= relay.winding_down  # the wind-down is not analysed
    late = max(t for wound, t in tilts if wound)
    assert late <= max(t for wound, t in tilts if not wound) and math.degrees(late) < 15.0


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


@pytest.mark.parametrize("method", ["sweep", "relay"])
def test_no_tune_starts_over_a_sweeps_gains(method):
    # a sweep's gains left on the vehicle would be read as the loop's own and put back
    session = open_session(None, math.inf, sim=ServerConfig(seed=1))
    try:
        session.params.set("HB_VEL_TI", 1e4)
        session.params.set("HB_VEL_IMAX", 0.0)
        plan = SweepPlan("speed", "x") if method == "sweep" else RelayPlan("speed", "x")
        runner = (SweepRunner if method == "sweep" else RelayRunner)(
            tune_mission(plan, 1), session, lambda *a: None, plan
        )
        result = runner.run()
        armed = session.link.telemetry.armed
    finally:
        session.close()
    assert result.outcome.value == "failed" and not armed and not result.params_set
    assert "the speed loop has a gain sweep's gains (HB_VEL_TI 10000, HB_VEL_IMAX 0)" in (
        result.reason
    )
