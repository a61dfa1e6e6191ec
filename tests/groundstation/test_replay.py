"""`replay` and `identify --write-params`: a simulator's log flown again on the model with its
own seed matches it (to what precision, measured), a vehicle that differs shows by how much,
bad logs are one line and exit 2 or 3; the fitted speed loop is written as the reduced
model's [reduced] table and read back by what `sim --params` and `replay --params` call.

The log is the session's `identify_speed` flight (seed 3, full model, default wind and GPS
noise, fast mode): 103 s of OFFBOARD, speed steps along x, then y.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from common.mavlink.tlog import TlogReader, TlogWriter
from groundstation.analysis.flight_data import load_flight
from groundstation.analysis.flight_identification import REDUCED_KEYS, identify_log, twin_params
from groundstation.analysis.intervals import Interval
from groundstation.analysis.replay import fly_replay
from groundstation.analysis.replay_compare import compare, write_comparison
from sim.param_file import load_param_file
from sim.params import SimParams
from sim.reduced import ReducedParams
from tests.groundstation.analysis_helpers import groundstation


def _segments(out: Path) -> dict[str, dict]:
    summary = json.loads((out / "replay.json").read_text(encoding="utf-8"))
    return {row["segment"]: row for row in summary["differences"]}


def test_a_simulator_log_replayed_with_its_seed_and_model_matches_it(flown, tmp_path):
    """The replay starts in the air where OFFBOARD began, its clock the log's vehicle's (so
    the same gusts and sensor noise come at the same instants): the airborne start's
    estimator and integrals differ from the flown take-off's at first, then die out.
    Measured on this log: the largest horizontal difference 0.102 m in the first 5 s, 7.3 mm
    from 10 s, 0.6 mm from 20 s, 3.6 um from 60 s (float32 positions); the speed loop fits
    of the two agree to three digits. Asserted with a margin of 2 to 30."""
    data = load_flight(flown / "flight.tlog")
    replay = fly_replay(data)
    assert (replay.model, replay.seed) == ("full", 3)  # from the log's summary.json
    t = data.pos.between(replay.start, replay.end).t
    dh = np.linalg.norm((data.pos.at(t) - replay.replayed.pos.at(t))[:, :2], axis=1)
    after = t - replay.start
    assert np.all(np.isfinite(dh))
    assert dh.max() < 0.2
    assert dh[after >= 10].max() < 0.02
    assert dh[after >= 20].max() < 0.005
    assert dh[after >= 60].max() < 1e-4
    comparison = compare(replay)
    written = write_comparison(comparison, tmp_path / "replay")
    assert {p.name for p in written} >= {"position.png", "speed.png", "track.png", "replay.json"}
    rows = _segments(tmp_path / "replay")
    assert rows["steps y"]["max_h"] < 0.005 and rows["steps y"]["max_v"] < 0.005
    assert len(comparison.fits) == 2
    for fit in comparison.fits:
        for name in ("gain", "tau", "delay"):
            assert fit["replayed"][name] == pytest.approx(fit["logged"][name], rel=0.01)


def test_a_vehicle_that_differs_shows_the_difference(flown, tmp_path):
    """The same log replayed on a vehicle carrying the paper's 200 g payload, same seed:
    measured on steps y an RMS of 0.032 m and a maximum of 0.079 m (0.00001 and 0.0002 m
    on the same vehicle), and its speed loop's gain up by 17-20 % (K 7.76 and 10.8 against the
    log's 6.65 and 8.98). Beware: another seed alone differs more (0.19 m RMS on the chirp
    log): a difference of vehicle shows against the log's own seed."""
    params = tmp_path / "payload.toml"
    params.write_text("[vehicle]\npayload_mass = 0.2\n", encoding="utf-8")
    out = tmp_path / "replay"
    done = groundstation(
        "replay", str(flown / "flight.tlog"), "--params", str(params), "--out", str(out)
    )
    assert done.returncode == 0, done.stderr
    assert "rms dh [m]" in done.stdout and "speed loop, steps y y" in done.stdout
    rows = _segments(out)
    assert 0.015 < rows["steps y"]["rms_h"] < 0.1
    assert rows["steps y"]["max_h"] > 0.04
    summary = json.loads((out / "replay.json").read_text(encoding="utf-8"))
    assert str(params) in summary["settings"]
    for fit in summary["speed_loop"]:
        assert fit["replayed"]["gain"] > 1.1 * fit["logged"]["gain"]


def _copy(src: Path, dst: Path, keep=lambda frame: frame) -> None:
    """The tlog `src` record by record into `dst`, each frame through `keep` (None: drop)."""
    writer = TlogWriter(dst)
    for frame in TlogReader(src).frames():
        kept = keep(frame)
        if kept is not None:
            writer.write(
                kept if isinstance(kept, bytes) else frame.raw, frame.direction, frame.time
            )
    writer.close()


def _fixed_wing(frame):
    """A HEARTBEAT of the vehicle packed again as a fixed wing's."""
    if frame.msgid != mavlink.MAVLINK_MSG_ID_HEARTBEAT or frame.sysid != 1:
        return frame
    m = mavlink.MAVLink(None).decode(bytearray(frame.raw))
    m.type = mavlink.MAV_TYPE_FIXED_WING
    return m.pack(mavlink.MAVLink(None, srcSystem=frame.sysid, srcComponent=frame.compid))


def _offboard_begins(log: Path) -> float:
    data = load_flight(log)
    return data.start_unix + data.offboard_spans()[0][0]


def test_bad_logs_are_one_line_and_exit_2_or_3(flown, tmp_path):
    log = flown / "flight.tlog"
    targets = (mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
               mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED)  # fmt: skip
    _copy(log, tmp_path / "no_setpoints.tlog", lambda f: None if f.msgid in targets else f)
    begins = _offboard_begins(log)
    _copy(log, tmp_path / "cut.tlog", lambda f: f if f.time < begins - 2.0 else None)
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(cut.read_bytes() + log.read_bytes()[:20])  # and half a record
    _copy(log, tmp_path / "fixed_wing.tlog", _fixed_wing)
    weak = tmp_path / "weak.toml"
    weak.write_text("[vehicle]\nk_thrust = 1.8e-6\n", encoding="utf-8")  # barely hovers
    bad = tmp_path / "bad.toml"
    bad.write_text("[reduced]\nspeed_gian = 9.0\n", encoding="utf-8")
    cases = [
        ([str(tmp_path / "no_setpoints.tlog")], 2, "no streamed reference"),
        ([str(cut)], 2, "no stretch flown in OFFBOARD"),
        ([str(tmp_path / "fixed_wing.tlog")], 2, "MAV_TYPE 1, not a multirotor"),
        ([str(log), "--params", str(weak)], 3, "could not fly the log's setpoints"),
        ([str(log), "--params", str(bad)], 2, "did you mean 'speed_gain'"),
        ([str(tmp_path / "nothing.tlog")], 2, "no such file"),
    ]
    for args, status, why in cases:
        done = groundstation("replay", *args, "--out", str(tmp_path / "out"))
        assert done.returncode == status, (args, done.stderr)
        assert why in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert "Traceback" not in done.stderr


def test_a_log_cut_short_inside_offboard_is_replayed_up_to_its_end(flown, tmp_path):
    log = flown / "flight.tlog"
    cut = tmp_path / "flight.tlog"
    until = _offboard_begins(log) + 40.0
    _copy(log, cut, lambda f: f if f.time < until else None)
    cut.write_bytes(cut.read_bytes() + log.read_bytes()[:20])
    done = groundstation("replay", str(cut), "--out", str(tmp_path / "out"))
    assert done.returncode == 0, done.stderr
    assert "cut short at" in done.stdout
    summary = json.loads((tmp_path / "out/replay.json").read_text(encoding="utf-8"))
    assert summary["truncated"] and summary["end"] < summary["start"] + 41


def test_identify_writes_the_fitted_speed_loop_as_a_reduced_table(flown, tmp_path):
    """`identify --write-params`: the mean of the identified fits, six significant digits,
    read back by `load_param_file` (what `sim --params` and `replay --params` call); a replay
    on that twin identifies the loop written (measured: K within 2 %)."""
    log = flown / "flight.tlog"
    target = tmp_path / "twin.toml"
    done = groundstation("identify", str(log), "--loop", "speed", "--write-params", str(target))
    assert done.returncode == 0, done.stderr
    assert f"written to {target}" in done.stdout
    params, reduced = load_param_file(target)
    assert params == SimParams()  # the [reduced] table alone
    expected, used = twin_params(identify_log(log, "speed"))
    names = ", ".join(f"{r.stretch} {r.axis}" for r in used)
    assert f"(fits: {names})" in target.read_text(encoding="utf-8")
    for key, value in expected.items():
        assert getattr(reduced, key) == float(f"{value:.6g}")
    assert (reduced.rate_gain, reduced.rate_tau) == (ReducedParams().rate_gain, 0.001)
    out = tmp_path / "replay"
    done = groundstation(
        "replay", str(log), "--model", "reduced", "--params", str(target), "--out", str(out)
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "replay.json").read_text(encoding="utf-8"))
    assert summary["model"] == "reduced" and str(target) in summary["settings"]
    for fit in summary["speed_loop"]:
        assert fit["replayed"]["gain"] == pytest.approx(reduced.speed_gain, rel=0.1)


def test_the_reduced_tables_names_are_the_reduced_models():
    fields = {f.name for f in dataclasses.fields(ReducedParams)}
    assert set(REDUCED_KEYS.values()) <= fields


def test_no_identified_fit_writes_no_model_and_bad_targets_are_refused(flown, tmp_path):
    rows = identify_log(flown / "flight.tlog", "speed")
    unknown = Interval(math.nan, math.nan)
    blind = [dataclasses.replace(r, intervals=dict.fromkeys(r.intervals, unknown)) for r in rows]
    with pytest.raises(ValueError, match="no model to write"):
        twin_params(blind)
    log = str(flown / "flight.tlog")
    for args, why in [
        (["--loop", "rate", "--write-params", str(tmp_path / "f.toml")], "speed loop's fit only"),
        (["--loop", "speed", "--write-params", str(tmp_path / "no/f.toml")], "no such directory"),
    ]:
        done = groundstation("identify", log, *args)
        assert done.returncode == 2 and why in done.stderr, done.stderr


def test_sim_params_reads_the_reduced_table(tmp_path):
    """`sim --params` goes through `load_param_file` too: a bad key of [reduced] is named."""
    bad = tmp_path / "twin.toml"
    bad.write_text("[reduced]\nspeed_gian = 9.0\n", encoding="utf-8")
    done = groundstation("sim", "--params", str(bad), timeout=60)
    assert done.returncode == 2, done.stderr
    assert "[reduced]: unknown key 'speed_gian' (did you mean 'speed_gain'?)" in done.stderr
