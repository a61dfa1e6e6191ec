"""The parameter file `groundstation sim --params` and `groundstation replay --params` read:
`sim.params.SimParams`' tables, and beside them an optional `[reduced]` table, the reduced
model's identified loops (`sim.reduced.ReducedParams`: what `groundstation identify
--write-params` writes). `SimParams.load` reads the first part alone and refuses the
`[reduced]` table, which is not a parameter of the full model.

    [reduced]
    speed_gain = 9.48    # K_s of STF(s) [m/s/rad]
    speed_tau = 0.87     # tau_s [s]
    speed_delay = 0.69   # L [s]
"""

from __future__ import annotations

from pathlib import Path

from common.param_schema import ParamError, from_table, read_toml
from sim.params import SimParams
from sim.reduced import ReducedParams

__all__ = ["load_param_file"]


def load_param_file(path: str | Path) -> tuple[SimParams, ReducedParams]:
    """The simulated vehicle's parameters and its reduced model's from the file at `path`;
    a one-line `ParamError` naming the file, table and key for anything wrong."""
    data = read_toml(path)
    table = data.pop(ReducedParams.SECTION, {})
    if not isinstance(table, dict):
        raise ParamError(f"{path}: '{ReducedParams.SECTION}' must be a table ([reduced])")
    reduced = from_table(ReducedParams, table, f"{path}: [{ReducedParams.SECTION}]")
    return SimParams.from_mapping(data, str(path)), reduced
