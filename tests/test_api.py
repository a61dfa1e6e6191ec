"""The Python API (`hummingbird`, docs/api.md): the page lists every name it exports and no
other, its table of telemetry rates is the vehicle's, `follow` streams a trajectory as the
ground station does, and the examples run."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hummingbird as hb
from autopilot.streams import DEFAULT_RATES
from common.mavlink.dialect import mavlink

ROOT = Path(__file__).resolve().parents[1]
PAGE = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
API, MAVLINK = PAGE.split("## On MAVLink")
TABLE_II = {"K": (6.13, 19.61), "tau": (0.63, 2.69), "L": (0.47, 0.84)}


def test_the_page_lists_every_name_of_the_api_and_no_other():
    rows = [line for line in API.splitlines() if line.startswith("| `")]
    listed = {  # what each table's first column names: an API name each
        re.match(r"\w+", term).group(0)
        for row in rows
        for term in re.findall(r"`([^`]+)`", row.split("|")[1])
    }
    assert listed <= set(hb.__all__), listed - set(hb.__all__)
    named = set(re.findall(r"`(\w+)", API))  # and every API name is on the page
    assert set(hb.__all__) <= named, set(hb.__all__) - named


def test_the_pages_telemetry_rates_are_the_vehicles():
    rows = [
        line.split("|")[1:4] for line in MAVLINK.splitlines() if re.match(r"\| [A-Z_]+ \|", line)
    ]
    table = {
        getattr(mavlink, f"MAVLINK_MSG_ID_{name.strip()}"): tuple(
            0.0 if "asked" in cell else float(cell) for cell in (normal, onboard)
        )
        for name, normal, onboard in rows
    }
    assert table == DEFAULT_RATES


def test_follow_streams_a_trajectory_from_its_start_and_home():
    ramp = hb.GoTo((0.0, 0.0, 3.0), (4.0, 0.0, 3.0), 1.0)
    home = np.array([10.0, 5.0, 0.0])
    setpoint = hb.follow(ramp, start=2.0, home=home)
    for t in (0.0, 2.0, 3.5, 7.0, 100.0):
        sp, want = setpoint(t)[0], ramp.sample(t - 2.0)
        np.testing.assert_array_equal(sp["pos"], want.pos + home)
        np.testing.assert_array_equal(sp["vel"], want.vel)
        np.testing.assert_array_equal(sp["acc"], want.acc)
        assert sp["yaw"] == want.yaw


def run(*args: str) -> str:
    done = subprocess.run(
        [sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def numbers(text: str, *names: str) -> list[float]:
    return [float(re.search(rf"\b{name} ([\d.]+)", text).group(1)) for name in names]


def test_the_lemniscate_example_flies_offline_alone_and_in_a_batch():
    single, batch, fit = run("examples/lemniscate.py", "--seeds", "2").splitlines()
    (largest,) = numbers(single, "max")
    assert 0.05 < largest < 0.5  # the paper's 0.5 m, on a path the paper did not fly
    each = re.search(r"error ([\d.]+), ([\d.]+) m", batch)
    assert each is not None and float(each.group(1)) == largest  # seed 1 alone or in a batch
    for name, value in zip(TABLE_II, numbers(fit, "K", "tau", "L"), strict=True):
        lo, hi = TABLE_II[name]
        assert lo <= value <= hi, fit


def test_the_log_example_fits_the_model_a_synthetic_log_was_made_with():
    # tests/data/make_synthetic_tlog.py: STF = 12 / (1.5 s + 1) e^(-0.6 s), sampled at 10 Hz
    printed = run("examples/fit_log.py", "tests/data/synthetic_flight.tlog")
    gain, tau, delay = numbers(printed, "K", "tau", "L")
    assert gain == pytest.approx(12.0, rel=0.01) and tau == pytest.approx(1.5, rel=0.02)
    assert 0.6 <= delay <= 0.65  # the 10 Hz samples laid on a 50 Hz grid: half a sample late
    bad = subprocess.run(
        [sys.executable, "examples/fit_log.py", "nowhere.tlog"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert bad.returncode == 2 and bad.stderr.strip() == "fit_log: nowhere.tlog: no such file"
