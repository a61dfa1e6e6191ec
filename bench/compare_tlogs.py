"""Do two versions of the code fly the same missions the same way? Flies each shipped
mission in fast mode (lockstep, a fixed seed) with the code of a git revision and with the
working tree, and compares the two tlogs message by message.

    python -m bench.compare_tlogs [--base REV] [--models full reduced] [--ignore TYPE ...]
                                  [MISSION ...]

The base is `BASE` unless given: the last revision meant to change the flights.

What may differ between two runs of the same code is left out of the comparison, and only
that: the wall-clock start (times are compared from the first lockstep grant's answer on,
and what was logged before it, stamped with the wall clock, is left out),
the ground station's own heartbeats (sent every second of wall time, so their number
depends on the machine's speed), a lockstep grant sent again when its ACK was slow to come
(and the repeated ACK), SYSTEM_TIME's Unix time, the sequence numbers of what the ground
station sent (its heartbeats shift them), and the interleaving of the two directions (each
is written by its own thread): each direction is compared as its own sequence. Everything
else must be equal: every message, field by field, its vehicle time, and the vehicle's
sequence number (counted from the first grant's answer, less the numbers its repeated ACKs
took).

`--ignore TYPE` leaves out one message type more (repeat it for several), for a change that
adds a message and should change nothing else: the messages of that type; the ground
station's SET_MESSAGE_INTERVAL or REQUEST_MESSAGE asking for it and the ACK that answers
each (the n-th ACK of that command answers its n-th request: `fly` waits for each ACK before
it sends the next); and, in the vehicle's sequence numbers, the numbers those messages took
(each message after them is compared at its number less the numbers the ignored ones took
before it: one each, where the vehicle numbers its packets).
Each line then says how many were left out. Exit status 0 if every mission is the same on
both.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

from bench.revision import ROOT, checkout, environment
from common.mavlink.dialect import mavlink
from common.mavlink.px4 import LOCKSTEP_COMMAND
from common.mavlink.tlog import SENT, TlogReader, TlogRecord

BASE = "b2e1fb4f4f2bf59f4a3db134380824bef415f479"
"""The revision compared with by default: the last commit that changed the tlogs on
purpose. Since #23's integrator (0a2a697, every full-model tlog changed once): SYS_STATUS's
sensor bits as PX4 sets them (088d74f, those three fields only), the simulator's ground
truth when asked for (f95a808, one message more, which `fly` asks for), and sequence
numbers that count (b2e1fb4, the sequence numbers only). A later change that means to
change the flights moves it, in a commit of its own after that change (a commit cannot name
itself)."""
MISSIONS = ("smoke", "altitude_steps", "ramps", "rectangle", "circle")

Entry = tuple[int, int, int, str, tuple]
"""(ms, source system, source component, type, fields) of one record."""


REQUESTS = (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_REQUEST_MESSAGE)
"""The commands that ask for a message (its id in param 1)."""


def _requests_for(records: list[TlogRecord], ids: set[int]) -> dict[int, set[int]]:
    """By command: the numbers (0 the first) of the requests asking for one of `ids`."""
    asked: dict[int, set[int]] = {c: set() for c in REQUESTS}
    seen = dict.fromkeys(REQUESTS, 0)
    for rec in records:
        command = getattr(rec.msg, "command", None)
        if rec.direction == SENT and rec.msg.get_type() == "COMMAND_LONG" and command in REQUESTS:
            if int(rec.msg.param1) in ids:
                asked[command].add(seen[command])
            seen[command] += 1
    return asked


def without(records: list[TlogRecord], ignore: tuple[str, ...]) -> list[tuple[TlogRecord, int]]:
    """The records but `ignore`'s messages, the requests for them and their ACKs, each with
    the sequence numbers the vehicle's ignored messages took before it."""
    ids = {getattr(mavlink, f"MAVLINK_MSG_ID_{name}") for name in ignore}
    asked = _requests_for(records, ids)
    acks = dict.fromkeys(REQUESTS, 0)
    prev_seq = records[0].msg.get_seq() if records else 0
    skipped = 0
    out = []
    for rec in records:
        msg, kind = rec.msg, rec.msg.get_type()
        command = getattr(msg, "command", None)
        if rec.direction != SENT:
            advance = (msg.get_seq() - prev_seq) % 256  # 1 a packet, or 0: not numbered
            prev_seq = msg.get_seq()
            if kind == "COMMAND_ACK" and command in REQUESTS:
                acks[command] += 1
                if acks[command] - 1 in asked[command]:
                    skipped += advance
                    continue
            if kind in ignore:
                skipped += advance
                continue
        elif kind in ignore or (
            kind == "COMMAND_LONG" and command in REQUESTS and int(msg.param1) in ids
        ):
            continue
        out.append((rec, skipped))
    return out


def normalised(tlog: Path, ignore: tuple[str, ...] = ()) -> tuple[dict[int, list[Entry]], int]:
    """Each direction's messages from the first lockstep answer on: (milliseconds since it,
    source system, component, type, fields, and for the vehicle's its sequence number since
    then), and how many records after it `ignore` left out. In lockstep every record is
    stamped with the vehicle's time, whole milliseconds after the clock's Unix start; the
    microseconds of that start (and the record format's two low bits, the direction) blur
    the rest."""
    out: dict[int, list[Entry]] = {0: [], SENT: []}
    records = list(TlogReader(tlog))
    t0_rec = next(
        r
        for r in records
        if r.msg.get_type() == "COMMAND_ACK" and r.msg.command == LOCKSTEP_COMMAND
    )
    t0, seq0 = t0_rec.time, t0_rec.msg.get_seq()
    kept = without(records, ignore)
    left_out = sum(r.time >= t0 for r in records) - sum(r.time >= t0 for r, _ in kept)
    last_grant: dict[int, int] = {}  # by direction: the last grant's target, ACK's time
    repeats = 0  # the vehicle's repeated grant ACKs left out: numbers they took
    for rec, skipped in kept:
        msg, kind = rec.msg, rec.msg.get_type()
        if rec.time < t0:
            continue
        if rec.direction == SENT and kind == "HEARTBEAT":
            continue
        if getattr(msg, "command", None) == LOCKSTEP_COMMAND:
            ms = msg.x if kind == "COMMAND_INT" else msg.result_param2
            if last_grant.get(rec.direction) == ms:
                repeats += rec.direction != SENT
                continue  # a grant sent again for want of a quick ACK, and its ACK
            last_grant[rec.direction] = ms
        fields = msg.to_dict()
        if kind == "SYSTEM_TIME":
            fields.pop("time_unix_usec")
        if rec.direction != SENT:
            fields["(seq)"] = (msg.get_seq() - seq0 - skipped - repeats) % 256
        out[rec.direction].append(
            (
                round((rec.time - t0) * 1e3),  # lockstep stamps are whole ms
                msg.get_srcSystem(),
                msg.get_srcComponent(),
                kind,
                tuple(sorted((k, repr(v)) for k, v in fields.items())),
            )
        )
    return out, left_out


def fly(code: Path, mission: Path, model: str, log_dir: Path) -> Path:
    """Fly `mission` with the code under `code`; returns its tlog."""
    env = {**environment(code), "PYTHONHASHSEED": "0"}
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "groundstation",
            "fly",
            str(mission),
            "--speed",
            "max",
            "--model",
            model,
            "--log-dir",
            str(log_dir),
        ],
        check=False,
        env=env,
        cwd=code,
        capture_output=True,
        text=True,
        timeout=600,
    )
    tlogs = list(log_dir.glob("*/flight.tlog"))
    if len(tlogs) != 1:
        raise SystemExit(
            f"{mission} with the code in {code}: no flight log "
            f"(exit {done.returncode}): {done.stderr.strip()[-500:]}"
        )
    return tlogs[0]


def compare(a: Path, b: Path, ignore: tuple[str, ...] = ()) -> str:
    """'' if the two tlogs are the same (but for `ignore`), else where they first differ."""
    (na, _), (nb, _) = normalised(a, ignore), normalised(b, ignore)
    for direction, name in ((0, "received"), (SENT, "sent")):
        x, y = na[direction], nb[direction]
        for i, (p, q) in enumerate(zip(x, y, strict=False)):
            if p != q:
                return f"{name} message {i} differs: {p[:4]} / {q[:4]}"
        if len(x) != len(y):
            return f"{name}: {len(x)} messages / {len(y)}"
    return ""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("missions", nargs="*", default=list(MISSIONS))
    parser.add_argument("--base", default=BASE, help="the revision to compare with")
    parser.add_argument("--models", nargs="+", default=["full", "reduced"])
    parser.add_argument(
        "--ignore",
        action="append",
        default=[],
        metavar="TYPE",
        help="a message type to leave out, with its requests and their ACKs (repeatable)",
    )
    args = parser.parse_args()
    ignore = tuple(args.ignore)
    for name in ignore:
        if not hasattr(mavlink, f"MAVLINK_MSG_ID_{name}"):
            parser.error(f"--ignore {name}: no such MAVLink message")
    differ = 0
    with tempfile.TemporaryDirectory() as tmp, checkout(args.base) as base:
        for name in args.missions:
            for model in args.models:
                mission = Path("missions") / f"{name}.toml"
                old = fly(base, mission, model, Path(tmp) / f"old-{name}-{model}")
                new = fly(ROOT, mission, model, Path(tmp) / f"new-{name}-{model}")
                entries, left_out = normalised(new, ignore)
                counts = {d: len(v) for d, v in entries.items()}
                why = compare(old, new, ignore)
                differ += bool(why)
                print(
                    f"{name:15} {model:8} {counts[0]:6} received, {counts[SENT]:5} sent"
                    + (f", {left_out} left out ({', '.join(ignore)})" if ignore else "")
                    + ": "
                    + (f"DIFFERENT: {why}" if why else "identical"),
                    flush=True,
                )
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
