"""The gains `tune` found, as a parameter file: the `[controller]` table that `groundstation
sim --params FILE` (and `sim.params.SimParams.load`) reads, and below it, commented out, the
same gains by their MAVLink names for a mission's `[params]` table, which sets them on any
vehicle for one flight.
"""

from __future__ import annotations

from pathlib import Path

from groundstation.tune.plans import PARAMS
from groundstation.tune.rules import Gains, Oscillation

__all__ = ["SIM_KEYS", "gains_file_text", "param_file_text", "table_text", "write_param_file"]

SIM_KEYS = {
    "HB_VEL_P": "vel_p",
    "HB_VEL_TI": "vel_ti",
    "HB_VEL_TD": "vel_td",
    "HB_POS_P": "pos_p",
    "HB_POS_TI": "pos_ti",
    "HB_POS_TD": "pos_td",
}
"""Each tuned parameter's key in the simulator's [controller] table (`sim.gains`, which
the ground station does not import: a test holds the two together)."""


def _number(v: float) -> str:
    """A TOML float, six significant digits."""
    text = f"{v:.6g}"
    return text if any(c in text for c in ".en") else text + ".0"


def table_text(comments: list[str], section: str, values: dict[str, float]) -> str:
    """A parameter file's `[section]` table of `values` (six significant digits) under
    `comments` (each line a TOML comment): the form `groundstation sim --params` reads, for
    `tune`'s and `search`'s gains and `identify`'s fitted loops alike."""
    lines = [*(f"# {c}" for c in comments), f"[{section}]"]
    lines += [f"{key} = {_number(v)}" for key, v in values.items()]
    return "\n".join(lines) + "\n"


def gains_file_text(comments: list[str], values: dict[str, float]) -> str:
    """A parameter file of gains by their MAVLink names (`SIM_KEYS`), under `comments`: the
    `[controller]` table, then the same gains as a mission's `[params]` lines, commented."""
    table = table_text(
        [*comments, "for `groundstation sim --params FILE` (the simulated vehicle's gains):"],
        "controller",
        {SIM_KEYS[name]: v for name, v in values.items()},
    )
    lines = [
        table,
        "# for a mission's [params] (set on any vehicle for its flight), these lines:",
        "# [params]",
        *(f"# {name} = {_number(v)}" for name, v in values.items()),
    ]
    return "\n".join(lines) + "\n"


def param_file_text(loop: str, rule: str, gains: Gains, osc: Oscillation) -> str:
    """The file's text for the gains of `rule` on `loop`."""
    values = dict(zip(PARAMS[loop], (gains.kp, gains.ti, gains.td), strict=True))
    why = f"groundstation tune --loop {loop}: rule {rule}, from K_cr {osc.k_cr:.4g} and "
    return gains_file_text([why + f"T_cr {osc.t_cr:.4g} s"], values)


def write_param_file(path: Path, loop: str, rule: str, gains: Gains, osc: Oscillation) -> None:
    """Write `param_file_text` to `path` (OSError as the disk says)."""
    path.write_text(param_file_text(loop, rule, gains, osc), encoding="utf-8")
