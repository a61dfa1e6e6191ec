"""The bridge's parameter file: the values that differ from the defaults, kept across
restarts, as PX4 keeps its parameters.

The file is the form `sim --params` reads (TOML, one table per section, the fields that
differ from the defaults). At start the bridge reads it and says which values are in force
beside the defaults; every change the endpoint applies (a PARAM_SET taken, the gains a
flight set put back as it ends) is written back at once, through a temporary file and a
rename, so a crash never leaves half a file. `--reset-params` starts from the defaults and
rewrites the file with nothing in it.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import tomli_w

from common.param_schema import specs
from sim.params import SimParams

__all__ = ["ParamFile"]


class ParamFile:
    """The parameter file at `path`, over the defaults (`SimParams()`)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.defaults = SimParams()

    def load(self) -> SimParams:
        """The parameters the file holds over the defaults (the defaults if there is no
        file); a bad file is a one-line `ParamError` naming it and the key."""
        return SimParams.load(self.path) if self.path.exists() else self.defaults

    def save(self, params: SimParams) -> None:
        """Write what differs from the defaults (OSError if the disk refuses)."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(tomli_w.dumps(self.differences(params)), encoding="utf-8")
        os.replace(tmp, self.path)

    def differences(self, params: SimParams) -> dict[str, dict[str, Any]]:
        """{section: {field: value}} of what differs from the defaults."""
        full, base = params.to_mapping(), self.defaults.to_mapping()
        out = {}
        for section, table in full.items():
            changed = {k: v for k, v in table.items() if v != base[section].get(k)}
            if changed:
                out[section] = changed
        return out

    def describe(self, params: SimParams) -> str:
        """The values in force beyond the defaults, by their MAVLink names where they have
        one ("defaults" if none)."""
        said = []
        for section, table in self.differences(params).items():
            names = specs(getattr(params, section))
            for field, value in table.items():
                spec = names.get(field)
                name = spec.px4_name if spec and spec.px4_name else f"{section}.{field}"
                said.append(f"{name} {value:g}" if isinstance(value, float) else f"{name} {value}")
        return ", ".join(said) if said else "defaults"
