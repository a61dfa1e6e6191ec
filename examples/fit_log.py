"""Load a flight log and fit the paper's speed loop (eq. 13) to it, with the Python API
(docs/api.md): pitch to east speed, K / (tau s + 1) e^(-L s), over the stretch flown in
OFFBOARD (or all of the log), with 95 % intervals.

    groundstation fly missions/identify_speed_chirp.toml --speed max     # makes a log
    python examples/fit_log.py logs/<time>-identify_speed_chirp/flight.tlog [--end 53]

Any tlog does: this ground station's, MAVProxy's, QGroundControl's. The vehicle should face
east (yaw 0), as the missions fly; `groundstation identify` does the same for either axis
and any heading.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import hummingbird as hb

RATE = 50.0
"""[Hz] The grid the log's samples are laid on for the fit."""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", type=Path, help="a flight log (tlog)")
    parser.add_argument("--start", type=float, help="[s of the log] fit from here")
    parser.add_argument("--end", type=float, help="[s of the log] fit up to here")
    args = parser.parse_args()
    try:
        data = hb.load_flight(args.log)
        data.require("att", "vel")
    except hb.LogError as exc:
        print(f"fit_log: {exc}", file=sys.stderr)
        return 2
    spans = data.offboard_spans()
    start, end = spans[0] if spans else (float(data.vel.t[0]), float(data.vel.t[-1]))
    start = start if args.start is None else args.start
    end = end if args.end is None else args.end
    t = np.arange(start, end, 1.0 / RATE)
    pitch, speed = data.att.at(t)[:, 1], data.vel.at(t)[:, 0]
    known = np.isfinite(pitch) & np.isfinite(speed)
    if known.sum() < 10:
        print(
            f"fit_log: {args.log}: no attitude and speed from {start:.1f} to {end:.1f} s",
            file=sys.stderr,
        )
        return 2
    fit = hb.fit_fopdt(t[known], pitch[known], speed[known], trim=True)
    ci = fit.intervals
    print(
        f"{args.log}: {start:.1f}-{end:.1f} s: K {fit.gain:.2f} {ci['gain'].text()}, "
        f"tau {fit.tau:.2f} {ci['tau'].text()} s, L {fit.delay:.2f} {ci['delay'].text()} s, "
        f"fit {fit.fit_percent:.0f} %"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
