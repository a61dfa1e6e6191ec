"""Fly a lemniscate on the simulated Hummingbird offline, with the Python API (docs/api.md):
a path of your own, the flight and its tracking error, the same on a batch of seeds, and the
speed loop of the paper's eq. 13 fitted to a chirp flown the same way.

    python examples/lemniscate.py [--seeds N]

No MAVLink and no ground station: `hb.fly` steps the vehicle at 1 kHz and gives it the
path's setpoint at 50 Hz, as `groundstation fly` streams it (a 65 s flight takes about a
second, most of it loading the simulator).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import numpy as np

import hummingbird as hb

HEIGHT = 3.0
"""[m] Where the vehicle flies."""


@dataclass(frozen=True)
class Lemniscate:
    """Bernoulli's figure-eight of half-width `size` [m] through `centre`, once round in
    `period` seconds, speeding up from rest over `ramp` seconds and slowing down at the end:
    a trajectory is anything with a `duration` and a `sample(t)` giving a `hb.Setpoint`."""

    centre: tuple[float, float, float]
    size: float = 3.0
    period: float = 60.0
    ramp: float = 5.0

    @property
    def duration(self) -> float:
        return self.period

    def _angle(self, t: float) -> tuple[float, float, float]:
        """The curve's parameter, its rate and its acceleration at t: a cosine ramp of the
        rate up at the start and down at the end, constant between."""
        t = min(max(t, 0.0), self.period)
        r, cruise = self.ramp, 2 * math.pi / (self.period - self.ramp)
        if t < r:
            a = cruise * (t / 2 - r / (2 * math.pi) * math.sin(math.pi * t / r))
            return (
                a,
                cruise * (1 - math.cos(math.pi * t / r)) / 2,
                cruise * math.pi / (2 * r) * math.sin(math.pi * t / r),
            )
        if t > self.period - r:
            a, rate, acc = self._angle(self.period - t)
            return 2 * math.pi - a, rate, -acc
        return cruise * (t - r / 2), cruise, 0.0

    def _point(self, angle: float) -> np.ndarray:
        theta = angle + math.pi / 2  # begins (and ends) at the crossing, the centre
        s, c = math.sin(theta), math.cos(theta)
        return np.array([self.size * c / (1 + s * s), self.size * s * c / (1 + s * s)])

    def sample(self, t: float) -> hb.Setpoint:
        angle, rate, acc = self._angle(t)
        h = 1e-4  # the curve's first and second derivatives, by central differences
        p, ahead, behind = self._point(angle), self._point(angle + h), self._point(angle - h)
        d1, d2 = (ahead - behind) / (2 * h), (ahead - 2 * p + behind) / (h * h)
        x, y, z = self.centre
        return hb.Setpoint(
            np.array([x + p[0], y + p[1], z]),
            np.append(d1 * rate, 0.0),
            np.append(d2 * rate * rate + d1 * acc, 0.0),
            0.0,
        )


def horizontal(pos: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Horizontal distance [m] of positions (n, 3) from the reference (n, 3)."""
    return np.linalg.norm(pos[:, :2] - ref[:, :2], axis=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=4, help="vehicles in the batch")
    args = parser.parse_args()
    start = (0.0, 0.0, HEIGHT)
    # a hover first: a vehicle made airborne starts with its estimator and integrators empty
    path = hb.Path((("hover", hb.Hover(start, 5.0)), ("lemniscate", Lemniscate(start))))
    params = hb.SimParams()  # the calibrated Hummingbird, in the default wind and GPS noise

    vehicle = hb.SimVehicle(params, seed=1, position=start, airborne=True)
    record = hb.fly(vehicle, hb.follow(path, start=vehicle.time), path.duration)
    ref = np.array([path.sample(t).pos for t in record.t])  # where the path was at each sample
    on = record.t >= 5.0
    error, truth = horizontal(record.est_pos, ref)[on], horizontal(record.true_pos, ref)[on]
    print(
        f"lemniscate, {path.duration:.0f} s, seed 1: tracking error max {error.max():.3f} m, "
        f"rms {np.sqrt(np.mean(error**2)):.3f} m (the estimate, as a flight reports it); "
        f"the true position's max {truth.max():.3f} m (the GPS wanders)"
    )

    # the same path on a batch: one vehicle per seed, stepped together
    vehicles = [
        hb.SimVehicle(params, seed=s, position=start, airborne=True)
        for s in range(1, args.seeds + 1)
    ]
    batch = hb.VehicleBatch(vehicles)
    setpoint = hb.follow(path)
    every = round(1 / (50.0 * hb.DT))  # control steps between setpoints: 50 Hz
    worst = np.zeros(batch.size)
    while batch.time < path.duration - 1e-9:
        batch.set_setpoint(setpoint(batch.time))  # one setpoint for all
        batch.step(every)
        if batch.time >= 5.0:
            here = np.tile(path.sample(batch.time).pos, (batch.size, 1))
            worst = np.maximum(worst, horizontal(batch.est["pos"], here))
    each = ", ".join(f"{w:.3f}" for w in worst)
    print(f"batch of seeds 1-{batch.size}: largest tracking error {each} m")

    # the speed loop's model (eq. 13), fitted to a chirp of east speed flown the same way
    chirp = hb.Path(
        (("hover", hb.Hover(start, 5.0)), ("chirp", hb.Excite(start, "x", "chirp", 1.0, 8.0, 48.0)))
    )
    vehicle = hb.SimVehicle(params, seed=3, position=start, airborne=True)
    record = hb.fly(vehicle, hb.follow(chirp), chirp.duration)
    flown = record.t >= 5.0
    fit = hb.fit_fopdt(
        record.t[flown], record.est_euler[flown, 1], record.est_vel[flown, 0], trim=True
    )
    ci = fit.intervals
    print(
        f"speed loop from pitch to east speed: K {fit.gain:.2f} {ci['gain'].text()}, "
        f"tau {fit.tau:.2f} {ci['tau'].text()} s, L {fit.delay:.2f} {ci['delay'].text()} s, "
        f"fit {fit.fit_percent:.0f} % (Table II: K 6.1-19.6, tau 0.63-2.69 s, L 0.47-0.84 s)"
    )


if __name__ == "__main__":
    main()
