"""How much thrust one thrust count gives on this vehicle against the model's, estimated in
flight from the IMU's specific force, and the land detector's verdict in the air, which
that estimate makes doubtful.

The bridge turns the cascade's collective U1 [N] into thrust counts through the model's
maximum thrust, and the altitude loop (sliding mode, no integral) relies on it: a vehicle
that hovers at 12 % less thrust than the model climbs above its setpoint until the land
detector sees "low thrust, still, below 1 m" and cuts the thrust. Airborne, the body-z
specific force times the mass is the thrust the rotors give; that and the thrust the counts
sent should give by the model are low-passed alike (`TAU`), and their ratio is the estimate
(within `BOUNDS`). It starts from the props-off check's R/C hover, or 1 (the model).

`HoverLearning` feeds it samples only in the air (`AIRBORNE` above the ground reference,
the height where the bridge started the motors) with the thrust well above idle, and takes
the land detector's verdict there only once it has held `LANDED_PERSIST` seconds, still: a
vehicle hovering low on a wrong estimate must not have its thrust cut, but a height that
drifted must not keep a vehicle on the ground from being landed. What was learned while the
verdict was doubted is then forgotten: it may have been the ground's push.

An accelerometer reading outside `FLYING_G` along the thrust for `IMPLAUSIBLE` seconds in
the air, an estimate held at one of its bounds for `PINNED` seconds, or a climb faster than
`CLIMB` for as long on less than the hover thrust, is no vehicle the bridge can fly: an
accelerometer read with another sign or scale than the bridge assumes does that (the
estimate pinned at 0.6, the vehicle climbing away), and `fault` says so, for the bridge to
let go to the pilot. On the ground, an accelerometer that does not read about 1 g up
(`at_rest_problem`) refuses the arm.
"""

from __future__ import annotations

import math

import numpy as np

from asctec.units import G

__all__ = [
    "AIRBORNE",
    "BOUNDS",
    "LANDED_PERSIST",
    "HoverLearning",
    "ThrustRatio",
    "at_rest_problem",
]

TAU = 2.0
"""Time constant [s] of the estimate: slow against the altitude loop, fast against a flight."""
BOUNDS = (0.6, 1.6)
"""The estimate stays within these: beyond, the vehicle is not the one modelled."""
AIRBORNE = 0.3
"""Height [m] above the ground reference above which the vehicle is in the air: the land
detector's verdict is not taken there, and the thrust estimate learns."""
LANDED_PERSIST = 3.0
"""Seconds the land detector must hold its verdict above `AIRBORNE` before it is taken."""
IDLE_SHARE = 0.3
"""A sample teaches the estimate only while the thrust sent gives more than this share of
the weight by the model (well above idle)."""
STILL = 0.2
"""Climb rate [m/s] up to which the vehicle is still: the land detector's verdict is
doubted only then."""
PINNED = 3.0
"""Seconds the estimate may stay at a bound (or the vehicle climb on less than hover)."""
CLIMB = 0.5
"""[m/s] A climb this fast on less than the hover thrust is not the vehicle modelled."""
UNDER_HOVER = 0.9
"""Thrust below this share of the hover thrust is "less than hover"."""
AT_REST = (0.8, 1.2)
"""[g] What the accelerometer of a vehicle on the ground may read; it must point up within
`AT_REST_TILT` degrees."""
AT_REST_TILT = 30.0
FLYING_G = (0.3, 2.5)
"""[g] The specific force along the thrust of a vehicle flying on thrust well above idle."""
IMPLAUSIBLE = 1.0
"""Seconds the accelerometer may read outside `FLYING_G` in the air."""


class ThrustRatio:
    """Thrust per count on the vehicle over thrust per count in the model."""

    def __init__(self, hover_thrust: float, initial: float = 1.0) -> None:
        if not BOUNDS[0] <= initial <= BOUNDS[1]:
            raise ValueError(
                f"thrust ratio {initial:.2f} is outside {BOUNDS[0]}-{BOUNDS[1]}: "
                "not the vehicle the model describes"
            )
        self.initial = initial
        self._given = initial * hover_thrust  # low-passed thrust given [N]
        self._modelled = hover_thrust  # low-passed thrust the counts give by the model [N]
        self.samples = 0

    @property
    def value(self) -> float:
        """The current estimate."""
        lo, hi = BOUNDS
        return min(hi, max(lo, self._given / self._modelled))

    def snapshot(self) -> tuple[float, float]:
        """The estimate's state, to go back to (`restore`)."""
        return self._given, self._modelled

    def restore(self, state: tuple[float, float]) -> None:
        """Forget what was learned since `snapshot` (it was learned on the ground)."""
        self._given, self._modelled = state

    def update(self, given: float, modelled: float, dt: float) -> None:
        """One airborne sample: `given` = mass x body-z specific force [N], `modelled` = the
        thrust the counts just sent give by the model [N], `dt` since the last [s]."""
        a = min(1.0, dt / TAU)
        self._given += a * (given - self._given)
        self._modelled += a * (modelled - self._modelled)
        self.samples += 1


class HoverLearning:
    """The `ThrustRatio` taught in the air, and the land detector doubted there."""

    def __init__(self, ratio: ThrustRatio) -> None:
        self.ratio = ratio
        self.ground = 0.0
        """Height of the ground [m, the estimator's z]: where the bridge started the motors."""
        self._claim = 0.0  # [s] the land detector claiming ground in the air
        self._before_claim = ratio.snapshot()
        self._pinned = 0.0  # [s] the estimate at a bound
        self._climbing = 0.0  # [s] climbing on less than hover thrust
        self._implausible = 0.0  # [s] the accelerometer outside FLYING_G

    def airborne(self, height: float) -> bool:
        """`height` [m, the estimator's z] is in the air."""
        return height - self.ground > AIRBORNE

    def learn(
        self, modelled: float, given: float, weight: float, height: float, dt: float | None
    ) -> None:
        """One sample if the vehicle is in the air with the thrust well above idle: counts
        that give `modelled` [N] by the model flew it for `dt` [s], and the IMU says they
        gave `given` [N] (mass x body-z specific force); `weight` [N] by the model."""
        if dt and self.airborne(height) and modelled > IDLE_SHARE * weight:
            self.ratio.update(given, modelled, dt)

    def landing_doubted(
        self, landed: bool, contact: bool, height: float, climb: float, dt: float
    ) -> bool:
        """The land detector's verdict this cycle (`landed`, or only `contact`) at `height`
        and `climb` [m/s]: True when a `landed` must not be taken yet (in the air, still,
        claimed for less than `LANDED_PERSIST`). Once the claim has held that long it is
        taken, and what was learned meanwhile is forgotten."""
        if not ((landed or contact) and self.airborne(height)) or abs(climb) > STILL:
            self._claim = 0.0
            return False
        if self._claim == 0.0:  # what is learned from here may be the ground's push
            self._before_claim = self.ratio.snapshot()
        self._claim += dt
        if not landed:
            return False
        if self._claim < LANDED_PERSIST:
            return True
        self.ratio.restore(self._before_claim)  # on the ground after all: the height drifted
        return False

    def watch_from_rest(self) -> None:
        """A new flight: the fault watch starts afresh."""
        self._pinned = self._climbing = self._implausible = 0.0

    def fault(
        self, counts: float, hover_counts: float, climb: float, along: float, dt: float
    ) -> str | None:
        """Why this vehicle cannot be flown on the estimate (None: it can), after a cycle of
        `dt` [s] in the air that sent `counts` of thrust, `hover_counts` being a hover's, the
        vehicle climbing at `climb` [m/s], the accelerometer reading `along` [g] along the
        thrust."""
        value = self.ratio.value
        strange = counts > IDLE_SHARE * hover_counts and not FLYING_G[0] <= along <= FLYING_G[1]
        self._implausible = self._implausible + dt if strange else 0.0
        if self._implausible >= IMPLAUSIBLE:
            return (
                f"the accelerometer reads {along:.2f} g along the thrust in the air: its sign "
                "or scale is not what the bridge assumes"
            )
        at_bound = value in BOUNDS
        self._pinned = self._pinned + dt if at_bound else 0.0
        climbing = climb > CLIMB and counts < UNDER_HOVER * hover_counts
        self._climbing = self._climbing + dt if climbing else 0.0
        if self._pinned >= PINNED:
            return (
                f"thrust per count held at its bound {value:.2f} for {PINNED:g} s: the "
                "thrust scale or the accelerometer is not what the bridge assumes"
            )
        if self._climbing >= PINNED:
            return f"climbing at {climb:.1f} m/s on less than the hover thrust"
        return None


def at_rest_problem(specific_force: np.ndarray) -> str | None:
    """Why the accelerometer of a vehicle still on the ground is not what the bridge
    assumes (None: about 1 g, up)."""
    size = float(np.linalg.norm(specific_force)) / G
    tilt = math.degrees(
        math.acos(max(-1.0, min(1.0, float(specific_force[2]) / max(size * G, 1e-9))))
    )
    if AT_REST[0] <= size <= AT_REST[1] and tilt <= AT_REST_TILT:
        return None
    return (
        f"the accelerometer reads {size:.2f} g, {tilt:.0f} deg from up, at rest: not 1 g up "
        "(its scale or sign; the props-off check's accelerometer step)"
    )
