"""Do two versions of the code fly the same missions the same way? Flies each shipped
mission in fast mode (lockstep, a fixed seed) with the code of a git revision and with the
working tree, and compares the two tlogs message by message.

    python -m bench.compare_tlogs [--base REV] [--models full reduced] [MISSION ...]

The base is `BASE` unless given: the last revision meant to change the flights.

What may differ between two runs of the same code is left out of the comparison, and only
that: the wall-clock start (times are compared from the first lockstep grant's answer on,
and what was logged before it, stamped with the wall clock, is left out),
the ground station's own heartbeats (sent every second of wall time, so their number
depends on the machine's speed), a lockstep grant sent again when its ACK was slow to come
(and the repeated ACK), SYSTEM_TIME's Unix time, the sequence numbers that the
heartbeats shift, and the interleaving of the two directions (each is written by its own
thread): each direction is compared as its own sequence. Everything else must be equal:
every message, field by field, and its vehicle time. Exit status 0 if every mission is the
same on both.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from bench.revision import ROOT, checkout
from common.mavlink.px4 import LOCKSTEP_COMMAND
from common.mavlink.tlog import SENT, TlogReader

BASE = "0a2a6971ab0fae41f8784a7aa9abd6f6b6e57ec2"
"""The revision compared with by default: the last commit that changed the tlogs on
purpose, #23's integrator (the motors' lag solved exactly, one RK4 step per ms), which
changed every full-model tlog once. A later change that means to change the flights
moves it, in a commit of its own after that change (a commit cannot name itself)."""
MISSIONS = ("smoke", "altitude_steps", "ramps", "rectangle", "circle")

Entry = tuple[int, int, int, str, tuple]
"""(ms, source system, source component, type, fields) of one record."""


def normalised(tlog: Path) -> dict[int, list[Entry]]:
    """Each direction's messages from the first lockstep answer on: (milliseconds since it,
    source system, component, type, fields). In lockstep every record is stamped with the
    vehicle's time, whole milliseconds after the clock's Unix start; the microseconds of
    that start (and the record format's two low bits, the direction) blur the rest."""
    out: dict[int, list[Entry]] = {0: [], SENT: []}
    records = list(TlogReader(tlog))
    t0 = next(
        r.time
        for r in records
        if r.msg.get_type() == "COMMAND_ACK" and r.msg.command == LOCKSTEP_COMMAND
    )
    last_grant: dict[int, int] = {}  # by direction: the last grant's target, ACK's time
    for rec in records:
        msg, kind = rec.msg, rec.msg.get_type()
        if rec.time < t0:
            continue
        if rec.direction == SENT and kind == "HEARTBEAT":
            continue
        if getattr(msg, "command", None) == LOCKSTEP_COMMAND:
            ms = msg.x if kind == "COMMAND_INT" else msg.result_param2
            if last_grant.get(rec.direction) == ms:
                continue  # a grant sent again for want of a quick ACK, and its ACK
            last_grant[rec.direction] = ms
        fields = msg.to_dict()
        if kind == "SYSTEM_TIME":
            fields.pop("time_unix_usec")
        out[rec.direction].append(
            (
                round((rec.time - t0) * 1e3),  # lockstep stamps are whole ms
                msg.get_srcSystem(),
                msg.get_srcComponent(),
                kind,
                tuple(sorted((k, repr(v)) for k, v in fields.items())),
            )
        )
    return out


def fly(code: Path, mission: Path, model: str, log_dir: Path) -> Path:
    """Fly `mission` with the code under `code`; returns its tlog."""
    env = dict(os.environ, PYTHONPATH=str(code), PYTHONHASHSEED="0")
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


def compare(a: Path, b: Path) -> str:
    """'' if the two tlogs are the same, else where they first differ."""
    na, nb = normalised(a), normalised(b)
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
    args = parser.parse_args()
    differ = 0
    with tempfile.TemporaryDirectory() as tmp, checkout(args.base) as base:
        for name in args.missions:
            for model in args.models:
                mission = Path("missions") / f"{name}.toml"
                old = fly(base, mission, model, Path(tmp) / f"old-{name}-{model}")
                new = fly(ROOT, mission, model, Path(tmp) / f"new-{name}-{model}")
                counts = {d: len(v) for d, v in normalised(new).items()}
                why = compare(old, new)
                differ += bool(why)
                print(
                    f"{name:15} {model:8} {counts[0]:6} received, {counts[SENT]:5} sent: "
                    + (f"DIFFERENT: {why}" if why else "identical"),
                    flush=True,
                )
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
