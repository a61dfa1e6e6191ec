"""Gains set in flight last for that flight: the loops' parameters (the controller's and
the estimator's sections) the vehicle had when it armed come back, by the vehicle's own
doing, when a failsafe takes over, when the vehicle is handed to its R/C pilot, and when it
disarms, said in a STATUSTEXT and announced with each parameter's PARAM_VALUE.

So a ground station that goes silent mid-experiment (a gain sweep flies the speed loop as P
alone near its ultimate gain) cannot leave experimental gains flying the failsafe's hold and
landing, nor the pilot's recovery, nor the next flight. A gain meant to stay is set on the
ground, disarmed (`tune --apply` sets its gains after the landing). PX4 keeps a parameter
set in flight (and saves it); this vehicle keeps one set in flight for the flight only
(docs/px4-compat.md).
"""

from __future__ import annotations

import dataclasses

from sim.params import SimParams

__all__ = ["FLIGHT_SECTIONS", "FlightGains"]

FLIGHT_SECTIONS = ("controller", "estimator")
"""The parameter sections a flight's changes are undone in: the loops' gains and limits,
and the estimator's."""


class FlightGains:
    """The loops' parameters of the flight under way, as they were when it armed."""

    def __init__(self) -> None:
        self._armed_with: SimParams | None = None

    @property
    def flying(self) -> bool:
        """A flight is under way (armed since `armed`)."""
        return self._armed_with is not None

    def armed(self, params: SimParams) -> None:
        """A flight begins with `params`."""
        self._armed_with = params

    def restored(self, params: SimParams, ended: bool) -> SimParams | None:
        """`params` with the loops' sections put back as they were at the arm, or None if
        nothing changed in flight (or no flight is under way); `ended`: the flight is over
        (a disarm, a release), else it goes on (a failsafe)."""
        before = self._armed_with
        if ended:
            self._armed_with = None
        if before is None:
            return None
        sections = {
            name: getattr(before, name)
            for name in FLIGHT_SECTIONS
            if getattr(params, name) != getattr(before, name)
        }
        return dataclasses.replace(params, **sections) if sections else None
