"""`identify`: the FOPDT fit and its intervals on synthetic responses, the committed log
from another writer with a known model, the simulated vehicle's speed loop inside the
paper's Table II from a log flown in this run and from a chirp, and the excitation segment
those missions fly."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from groundstation.analysis.flight_identification import TABLES, identify_log
from groundstation.analysis.identification import fit_fopdt, simulate_fopdt
from groundstation.mission.schema import MissionError, parse_mission
from groundstation.trajectories import Excite
from tests.groundstation.analysis_helpers import ROOT, SYNTHETIC, groundstation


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
