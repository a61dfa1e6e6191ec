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
"""

from __future__ import annotations

__all__ = ["AIRBORNE", "BOUNDS", "LANDED_PERSIST", "HoverLearning", "ThrustRatio"]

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
