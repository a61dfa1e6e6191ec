"""`identify`: the FOPDT fit and its intervals on synthetic responses, the committed log
from another writer with a known model, the simulated vehicle's speed loop inside the
paper's Table II from a log flown in this run and from a chirp, and the excitation segment
those missions fly."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from groundstation.analysis.flight_identification import TABLES, identify_log
from groundstation.analysis.identification import fit_fopdt, simulate_fopdt
from groundstation.analysis.intervals import Interval, fit_intervals
from groundstation.mission.schema import MissionError, parse_mission
from groundstation.trajectories import Excite
from tests.groundstation.analysis_helpers import ROOT, SYNTHETIC, groundstation


def _chirp_experiment(seed: int, rho: float, sd: float) -> tuple[np.ndarray, ...]:
    """A flight's chirp stretch, synthetic: 48 s at 10 Hz from 1/32 to 1/4 Hz through a
    known FOPDT with a trim, in AR(1) noise of lag-one correlation `rho`."""
    t = np.arange(0.0, 48.0, 0.1)
    phase = 2 * np.pi * (t / 32 + (1 / 4 - 1 / 32) * t**2 / (2 * t[-1]))
    u = 0.08 * np.sin(phase) + TRUE["trim"]
    rng = np.random.default_rng(seed)
    w = rng.normal(0.0, sd, len(t) + 500)
    noise = np.zeros(len(w))
    for i in range(1, len(w)):
        noise[i] = rho * noise[i - 1] + w[i]
    y = simulate_fopdt(t, u - TRUE["trim"], TRUE["gain"], TRUE["tau"], TRUE["delay"])
    return t, u, y + noise[500:]


TRUE = {"gain": 10.0, "tau": 1.0, "delay": 0.65, "trim": 0.02, "gain/tau": 10.0}


@pytest.mark.parametrize(("rho", "sd"), [(0.97, 0.02), (0.0, 0.2)])
def test_the_95_percent_intervals_hold_the_truth_about_95_times_in_100(rho, sd):
    """The calibration of `identify`'s one method: 100 seeded synthetic chirps, correlated
    noise as on a flight (fit about 84 %) and white (57 %). Measured: 93, 93, 94 and 97 %
    for gain, tau, delay and K/tau in correlated noise; 94, 95, 92, 94 % in white (400
    seeds: 91-96 %); the trim's 87 % in correlated noise, a constant being the least
    sharp direction, is not asserted."""
    started = time.perf_counter()
    held = dict.fromkeys(("gain", "tau", "delay", "gain/tau"), 0)
    for seed in range(100):
        f = fit_fopdt(*_chirp_experiment(seed, rho, sd), trim=True)
        for name in held:
            held[name] += f.intervals[name].holds(TRUE[name])
            assert not f.intervals[name].identified or f.intervals[name].low > 0
    print(f"coverage in {rho} AR(1) noise: {held}")
    assert all(88 <= n <= 99 for n in held.values()), held
    assert time.perf_counter() - started < 30.0


def test_an_interval_stays_positive_and_an_unfixed_parameter_says_so():
    t, u, y = _chirp_experiment(0, 0.99, 0.05)  # a noisy stretch: wide, yet above zero
    f = fit_fopdt(t, u, y, trim=True)
    for name in ("gain", "tau", "delay"):
        iv = f.intervals[name]
        assert not iv.identified or 0 < iv.low < iv.high
    jac = np.column_stack([np.ones(50), np.ones(50) * (1 + 1e-14)])  # two columns alike
    found, _ = fit_intervals(
        np.array([1.0, 2.0]),
        jac,
        np.random.default_rng(0).normal(size=50),
        (False, False),
        np.zeros(2, bool),
    )
    assert not any(iv.identified for iv in found)
    assert Interval(1.0, 3.0).judge(0.5, 4.0) == "inside"
    assert Interval(1.0, 3.0).judge(2.0, 4.0) == "overlaps"
    assert Interval(1.0, 3.0).judge(4.0, 5.0) == "outside"
    assert Interval(math.nan, math.nan).judge(0.0, 1.0) == "unidentified"


def test_identify_recovers_the_synthetic_logs_model():
    (row,) = identify_log(SYNTHETIC, "speed")
    assert row.axis == "x"
    assert row.params["gain"] == pytest.approx(12.0, rel=1e-3)
    assert row.params["tau"] == pytest.approx(1.5, rel=1e-3)
    assert row.params["delay"] == pytest.approx(0.6, abs=1e-3)
    assert row.params["gain/tau"] == pytest.approx(8.0, rel=1e-3)
    assert row.params["trim"] == pytest.approx(0.0, abs=1e-3)  # the trim is returned


def test_identify_prints_units_k_over_tau_and_the_residuals_and_plots_the_fit(tmp_path):
    done = groundstation("identify", str(SYNTHETIC), "--loop", "speed", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    head = done.stdout.splitlines()[0]
    for column in ("gain [m/s/rad]", "tau [s]", "delay [s]", "gain/tau [m/s^2/rad]", "trim [deg]"):
        assert column in head
    assert "Ljung-Box" in done.stdout and "Warning" not in done.stderr
    assert (tmp_path / "identify-speed-step_4-x.pdf").stat().st_size > 5_000
    (row,) = json.loads(
        groundstation("identify", str(SYNTHETIC), "--loop", "speed", "--json").stdout
    )
    assert set(row["paper"]) == {"gain", "tau", "delay"} and row["whiteness"]["order"] >= 0
    lo, hi = row["ci95"]["gain"]
    assert lo <= row["params"]["gain"] <= hi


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
            assert r["paper"][name] in ("inside", "overlaps", "unidentified"), r
        assert r["fit_percent"] >= 70.0, r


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
