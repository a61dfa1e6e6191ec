"""The simulator's ground truth in a flight's log: what the vehicle streams
(HIL_STATE_QUATERNION, as PX4 SITL does) is its own true state at the same instants, `fly`'s
log has it, `report` judges the truth beside the estimate, and a log without it (the
bridge's, an older one) reports as before."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from common.frames import enu_to_ned, quat_enu_flu_to_ned_frd, rates_flu_to_frd
from common.mavlink.dialect import mavlink
from common.mavlink.tlog import TlogReader, TlogWriter
from groundstation.analysis.flight_data import load_flight
from groundstation.analysis.report import analyse, table
from groundstation.flight.session import open_session
from groundstation.mission.runner import MissionRunner
from groundstation.mission.schema import load_mission
from sim.server import ServerConfig
from tests.groundstation.analysis_helpers import ROOT, SYNTHETIC, groundstation

HIL = mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
TRUTH_KEYS = {"true_rms_h", "true_max_h", "true_rms_3d", "true_max_3d"}


def _fly_recording_the_truth(tlog: Path, model: str) -> dict[int, object]:
    """The smoke mission flown in lockstep in this process, its ground station's tlog in
    `tlog`; the simulator's own true state after every step it took, by its time [us]."""
    mission = load_mission(ROOT / "missions/smoke.toml")
    writer = TlogWriter(tlog)
    session = open_session(None, math.inf, sim=ServerConfig(seed=1, model=model), tlog=writer)
    seen: dict[int, object] = {}
    try:
        backend = session.vehicle.server.backend
        vehicle, advance = backend.vehicle, backend.advance

        def recording(steps: int) -> None:
            advance(steps)
            truth = vehicle.truth()  # the simulator's state itself, not the endpoint's way
            seen[round(truth.time * 1e6)] = truth

        backend.advance = recording
        result = MissionRunner(mission, session, lambda *a: None).run()
        assert result.outcome.value == "completed", result.reason
    finally:
        session.close()
        writer.close()
    return seen


@pytest.mark.parametrize("model", ["full", "reduced"])
def test_the_logged_truth_is_the_simulators_own_at_the_same_instants(tmp_path, model):
    tlog = tmp_path / "flight.tlog"
    seen = _fly_recording_the_truth(tlog, model)
    sent = [r.msg for r in TlogReader(tlog) if r.msg.get_type() == "HIL_STATE_QUATERNION"]
    assert len(sent) > 1000  # 50 Hz from the pre-flight on
    for msg in sent:
        truth = seen[msg.time_usec]  # stamped with an instant the simulator stood at
        q = np.float32(quat_enu_flu_to_ned_frd(truth.q_WB))  # as float32 fields carry them
        np.testing.assert_array_equal(np.float32(msg.attitude_quaternion), q)
        rates = (msg.rollspeed, msg.pitchspeed, msg.yawspeed)
        np.testing.assert_array_equal(
            np.float32(rates), np.float32(rates_flu_to_frd(truth.omega_B))
        )
        v = enu_to_ned(truth.vel_W) * 100
        assert np.abs(np.array([msg.vx, msg.vy, msg.vz]) - v).max() <= 0.5  # cm/s, rounded
    data = load_flight(tlog)
    stamps = sorted({m.time_usec for m in sent})
    assert len(data.true_pos) == len(stamps)
    want = np.array([seen[s].pos_W for s in stamps])
    err = data.true_pos.v - want
    # the fields' resolution: 1e-7 degrees (1.1 cm north, 0.95 cm east here) and 1 mm, and
    # the placing in the estimate's frame (GLOBAL_POSITION_INT against LOCAL_POSITION_NED)
    assert np.abs(err[:, :2]).max() < 0.0065 and np.abs(err[:, 2]).max() < 0.0012
    assert np.abs(err.mean(axis=0)).max() < 0.002  # no offset: the rounding cancels
    want_vel = np.array([seen[s].vel_W for s in stamps])
    assert np.abs(data.true_vel.v - want_vel).max() <= 0.0051
    est = data.pos.at(data.true_pos.t)
    ok = np.isfinite(est).all(axis=1)
    apart = float(np.abs(est[ok] - data.true_pos.v[ok]).max())
    if model == "full":  # the estimate (GPS, its latency, the estimator) is not the truth
        assert apart > 0.1
    else:  # the reduced model has no sensors: its truth is what it reports
        assert apart < 0.0065


def test_a_flown_logs_report_gives_the_true_error_beside_the_estimates(flown, tmp_path):
    out = tmp_path / "rep"
    log = str(flown / "flight.tlog")
    done = groundstation("report", log, "--out", str(out), "--json")
    assert done.returncode == 0, done.stderr
    (report,) = json.loads(done.stdout)
    offboard = [s for s in report["segments"] if s["samples"] > 0]
    assert offboard
    for s in offboard:
        assert s.keys() >= TRUTH_KEYS and all(s[k] is not None for k in TRUTH_KEYS)
        assert s["true_rms_h"] <= s["true_max_h"] <= s["true_max_3d"]
        assert s["true_max_3d"] != s["max_3d"]  # the truth, not the estimate again
    summary = json.loads((flown / "summary.json").read_text())  # judged on the estimate
    assert [c["value"] for c in report["checks"]] == [c["value"] for c in summary["checks"]]
    text = groundstation("report", log, "--out", str(out)).stdout
    assert "true max 3D [m]" in text and "truth: the simulator's true position" in text
    assert "the checks judge the estimate" in text
    assert "true rms h [m]" in (out / "report.md").read_text()
    for name in ("altitude", "position", "track", "error"):
        assert (out / f"{name}.png").stat().st_size > 10_000


def _without_truth(source: Path, target: Path) -> None:
    """A copy of the tlog without its HIL_STATE_QUATERNION records (as the bridge's, or a
    log older than the truth, is)."""
    data, kept, i = source.read_bytes(), [], 0
    while i < len(data):
        n = data[i + 9] + 12 + 8  # MAVLink 2: payload + header and CRC, + the time stamp
        msgid = data[i + 15] | data[i + 16] << 8 | data[i + 17] << 16
        if msgid != HIL:
            kept.append(data[i : i + n])
        i += n
    target.write_bytes(b"".join(kept))


def test_a_log_without_the_truth_reports_as_before(flown, tmp_path):
    bare = tmp_path / "flight.tlog"
    _without_truth(flown / "flight.tlog", bare)
    shutil.copy(flown / "summary.json", tmp_path)  # the same flight, the same segments
    assert HIL not in {f.msgid for f in TlogReader(bare).frames()}
    (with_truth,) = analyse([flown / "flight.tlog"])
    (without,) = analyse([bare])
    assert len(without.data.true_pos) == 0 and not without.has_truth
    for a, b in zip(with_truth.metrics, without.metrics, strict=True):
        assert a.row(truth=False) == b.row(truth=False)  # the estimate's figures unchanged
    done = groundstation("report", str(bare), "--out", str(tmp_path / "rep"), "--json")
    assert done.returncode == 0, done.stderr
    (report,) = json.loads(done.stdout)
    assert all(not TRUTH_KEYS & s.keys() for s in report["segments"])
    text = table([without]).split("\n", 1)[1]  # after the line naming the log
    assert "true" not in text and "truth" not in text
    (other,) = analyse([SYNTHETIC])  # another writer's log: none either
    assert not other.has_truth and "true" not in table([other]).split("\n", 1)[1]
