"""MAVLink 2 signing: key files, and a signed parser that takes only what is signed with its
key, refuses replays, and is not shut out by a forged timestamp."""

from __future__ import annotations

import hashlib
import io
import stat

import pytest

from common.mavlink.dialect import mavlink
from common.mavlink.signing import (
    SigningKeyError,
    read_key,
    rejected,
    sign,
    stamp_now,
    write_key,
)
from groundstation.cli import main

KEY, OTHER = bytes(range(32)), bytes(range(100, 132))


def heartbeat() -> mavlink.MAVLink_message:
    return mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)


def parser(key: bytes, sysid: int = 1) -> mavlink.MAVLink:
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    mav.robust_parsing = True
    sign(mav, key)
    return mav


def kinds(mav: mavlink.MAVLink, packet: bytes) -> list[str]:
    return [m.get_type() for m in mav.parse_buffer(bytes(packet)) or []]


def test_a_key_file_is_written_for_its_owner_only_and_read_back(tmp_path):
    path = tmp_path / "gcs.key"
    key = write_key(path)
    assert len(key) == 32 and read_key(path) == key
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    with pytest.raises(SigningKeyError, match="exists already"):
        write_key(path)
    assert read_key(path) == key  # not overwritten


@pytest.mark.parametrize(
    ("text", "why"),
    [(None, "no such key file"), ("zz" * 32, "64 hexadecimal"), ("ab" * 16, "this one 16")],
)
def test_a_bad_key_file_is_one_line(tmp_path, text, why):
    path = tmp_path / "bad.key"
    if text is not None:
        path.write_text(text)
    with pytest.raises(SigningKeyError, match=why) as info:
        read_key(path)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)


def test_keygen_on_the_command_line(tmp_path, capsys):
    path = tmp_path / "k"
    assert main(["keygen", str(path)]) == 0
    assert len(read_key(path)) == 32
    assert main(["keygen", str(path)]) == 2
    assert "exists already" in capsys.readouterr().err
    with pytest.raises(SystemExit) as done:
        main(["fly", "missions/smoke.toml", "--signing-key", str(tmp_path / "none")])
    assert done.value.code == 2


def test_keygen_from_a_passphrase_makes_mavproxys_key(tmp_path, capsys, monkeypatch):
    phrase = "correct-horse-battery-staple"
    monkeypatch.setattr("sys.stdin", io.StringIO(phrase + "\n"))
    assert main(["keygen", str(tmp_path / "k"), "--passphrase"]) == 0
    # MAVProxy's `signing key PASSPHRASE`: SHA-256 of the passphrase's ASCII bytes
    assert read_key(tmp_path / "k") == hashlib.sha256(phrase.encode()).digest()
    assert stat.S_IMODE((tmp_path / "k").stat().st_mode) == 0o600
    monkeypatch.setattr("sys.stdin", io.StringIO("short\n"))
    assert main(["keygen", str(tmp_path / "k2"), "--passphrase"]) == 2
    assert "at least 16 characters" in capsys.readouterr().err
    assert not (tmp_path / "k2").exists()


def test_only_what_is_signed_with_the_key_is_taken_and_a_replay_is_refused():
    vehicle, gcs = parser(KEY), parser(KEY, sysid=255)
    good = heartbeat().pack(gcs)
    assert kinds(vehicle, good) == ["HEARTBEAT"]
    assert kinds(vehicle, good) == ["BAD_DATA"]  # the same packet again: a replay
    assert kinds(vehicle, heartbeat().pack(mavlink.MAVLink(None, 255, 1))) == ["BAD_DATA"]
    assert kinds(vehicle, heartbeat().pack(parser(OTHER, sysid=255))) == ["BAD_DATA"]
    radio = mavlink.MAVLink_radio_status_message(200, 190, 100, 10, 10, 0, 0)
    assert kinds(vehicle, radio.pack(mavlink.MAVLink(None, 51, 68))) == ["RADIO_STATUS"]
    assert rejected(vehicle) == 3
    assert kinds(vehicle, heartbeat().pack(gcs)) == ["HEARTBEAT"]  # a fresh one: taken


def test_a_ground_station_started_minutes_after_the_vehicle_is_not_shut_out():
    # pymavlink adds one tick per message only: a vehicle up for two minutes signs with a
    # time two minutes old, which a new receiver takes for a stale stream, unless each
    # message is stamped with the wall clock first (stamp_now, as the endpoint does)
    vehicle = parser(KEY)
    vehicle.signing.timestamp -= 120 * 100_000  # signed at boot, two minutes ago
    stamp_now(vehicle)
    assert kinds(parser(KEY, sysid=255), heartbeat().pack(vehicle)) == ["HEARTBEAT"]
    stale = parser(KEY)
    stale.signing.timestamp -= 120 * 100_000
    assert kinds(parser(KEY, sysid=255), heartbeat().pack(stale)) == ["BAD_DATA"]


def test_a_forged_late_timestamp_does_not_shut_out_the_real_sender():
    # pymavlink's own check would record the forger's timestamp before seeing its
    # signature is wrong, and refuse every real packet after it as a replay
    vehicle, gcs = parser(KEY), parser(KEY, sysid=255)
    assert kinds(vehicle, heartbeat().pack(gcs)) == ["HEARTBEAT"]
    forger = parser(OTHER, sysid=255)
    forger.signing.timestamp += 10**12  # 115 days ahead
    assert kinds(vehicle, heartbeat().pack(forger)) == ["BAD_DATA"]
    assert kinds(vehicle, heartbeat().pack(gcs)) == ["HEARTBEAT"]
