"""How much thrust one thrust count gives on this vehicle against the model's, estimated in
flight from the IMU's specific force.

The bridge turns the cascade's collective U1 [N] into thrust counts through the model's
maximum thrust, and the altitude loop (sliding mode, no integral) relies on it: a vehicle
that hovers at 12 % less thrust than the model climbs above its setpoint until the land
detector sees "low thrust, still, below 1 m" and cuts the thrust. Airborne, the body-z
specific force times the mass is the thrust the rotors give; that and the thrust the counts
sent should give by the model are low-passed alike (`TAU`), and their ratio is the estimate
(within `BOUNDS`). It starts from the bench check's R/C hover, or 1 (the model).
"""

from __future__ import annotations

__all__ = ["BOUNDS", "ThrustRatio"]

TAU = 2.0
"""Time constant [s] of the estimate: slow against the altitude loop, fast against a flight."""
BOUNDS = (0.6, 1.6)
"""The estimate stays within these: beyond, the vehicle is not the one modelled."""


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
