"""`report` on a log flown in this run (the simulator in fast mode) and on a committed log
from another writer with known answers (tests/data/make_synthetic_tlog.py, which the last
test checks is what it writes); logs that are bad, cut short or without what an analysis
needs; a summary or mission beside the log that does not fit."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from groundstation.analysis.flight_data import LogError, load_flight
from groundstation.analysis.flight_identification import identify_log
from groundstation.analysis.report import analyse
from tests.groundstation.analysis_helpers import ROOT, SYNTHETIC, groundstation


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


def test_the_synthetic_log_is_what_its_generator_writes(tmp_path):
    copy = tmp_path / "make_synthetic_tlog.py"
    shutil.copy(ROOT / "tests/data/make_synthetic_tlog.py", copy)
    subprocess.run([sys.executable, str(copy)], check=True, capture_output=True, timeout=60)
    assert (tmp_path / "synthetic_flight.tlog").read_bytes() == SYNTHETIC.read_bytes()


def test_a_paper_grade_report_of_the_ramps_names_what_the_numbers_hide(tmp_path):
    done = groundstation(
        "fly", str(ROOT / "missions/ramps.toml"), "--speed", "max", "--log-dir", str(tmp_path)
    )
    assert done.returncode == 0, done.stdout + done.stderr
    log = next(tmp_path.glob("*/flight.tlog"))
    out = tmp_path / "rep"
    args = ("report", str(log), "--out", str(out), "--label", "full model")
    done = groundstation(*args, "--json")
    assert done.returncode == 0, done.stderr
    (report,) = json.loads(done.stdout)
    fast = next(s for s in report["segments"] if s["name"] == "fast leg")
    assert fast["level"] and fast["max_v"] > 0.3  # the climb at 5.7 m/s
    assert 1.0 < fast["max_speed"] < 2.0 and 0.0 < fast["speed_delay"] < 1.0  # paper: 1.4
    assert any("fast leg" in n and "off its height" in n for n in report["notes"])
    assert report["checks_from"] == "the flight (summary.json)"
    summary = json.loads((log.parent / "summary.json").read_text())
    assert [c["value"] for c in report["checks"]] == [c["value"] for c in summary["checks"]]
    leads = [c for c in report["checks"] if c["check"] == "delay" and c["value"] < 0]
    text = groundstation(*args, "--figure-numbers").stdout
    assert not leads or "a lead" in text
    for name in ("altitude", "position", "speed", "attitude", "track", "error"):
        assert (out / f"{name}.pdf").stat().st_size > 5_000
    (r,) = analyse([log], labels=["full model"])
    assert r.flown is not None and r.flown.label == "full model"
