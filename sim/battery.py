"""The flight battery: charge drawn by the rotors' induced power, and the pack voltage.

Each rotor of thrust T needs the ideal induced power T^1.5 / sqrt(2 rho A) (momentum theory);
the pack delivers it at `efficiency`, plus a constant draw for the electronics. The open-
circuit cell voltage follows a typical LiPo discharge curve; the pack sags by I R.
Stepped by the simulated vehicle's MAVLink backend; the state is three floats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.params import BatteryParams

__all__ = ["Battery", "BatteryState", "charge_from_voltage"]

# open-circuit voltage per cell [V] at state of charge 0, 0.1, ..., 1.0 (typical LiPo)
_OCV_SOC = np.linspace(0.0, 1.0, 11)
_OCV_V = np.array([3.30, 3.60, 3.69, 3.73, 3.77, 3.80, 3.84, 3.88, 3.95, 4.05, 4.20])


def charge_from_voltage(cell_voltage: float) -> float:
    """State of charge 0..1 read off the discharge curve (what a real pack's voltage tells,
    pessimistic under load)."""
    return float(np.interp(cell_voltage, _OCV_V, _OCV_SOC))


@dataclass(frozen=True)
class BatteryState:
    """What the battery reports."""

    voltage: float  # pack terminal voltage [V]
    current: float  # [A]
    remaining: float  # state of charge 0..1
    consumed_mah: float


class Battery:
    """A discharging pack; `step(dt, rotor_thrusts, air_density)` draws from it."""

    def __init__(self, params: BatteryParams) -> None:
        self.params = params
        self._charge = params.initial_charge  # state of charge 0..1
        self._current = params.electronics_current
        self._state = self._report()

    def step(self, dt: float, thrusts: np.ndarray, air_density: float) -> None:
        """Draw the current for `dt` seconds of rotors at `thrusts` [N each]."""
        p = self.params
        k = 1.0 / math.sqrt(2.0 * max(air_density, 1e-3) * p.rotor_area)
        induced = sum(max(t, 0.0) ** 1.5 for t in thrusts.tolist()) * k
        volts = max(self._state.voltage, 1.0)
        self._current = p.electronics_current + induced / p.efficiency / volts
        self._charge = max(0.0, self._charge - self._current * dt / 3.6 / p.capacity)
        self._state = self._report()

    @property
    def voltage_open(self) -> float:
        """Open-circuit pack voltage [V]."""
        return float(np.interp(self._charge, _OCV_SOC, _OCV_V)) * self.params.cells

    def state(self) -> BatteryState:
        """Voltage, current, charge and what was used."""
        return self._state

    def _report(self) -> BatteryState:
        p = self.params
        return BatteryState(
            voltage=self.voltage_open - self._current * p.internal_resistance,
            current=self._current,
            remaining=self._charge,
            consumed_mah=(p.initial_charge - self._charge) * p.capacity,
        )
