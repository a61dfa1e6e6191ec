"""Typed, documented, validated parameter sets: the machinery behind `sim.params` and `sim.gains`.

A parameter set is a frozen dataclass whose fields are declared with `param(...)`: a default,
a unit, a one-line description, bounds and a source. This module validates such dataclasses
(finite numbers, bounds, types), builds them from TOML tables with errors that name the file,
the table and the key, writes them back to TOML, and turns them into numpy records that the
compiled 1 kHz kernels read by field name (`p.mass`), so that a typo fails at compile time.

Who calls it: `sim.params` (vehicle, sensors, wind), `sim.gains` (onboard controller), and
everything that loads a parameter file (`groundstation sim --params FILE`).
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_type_hints

import numpy as np

__all__ = [
    "ParamError",
    "ParamSpec",
    "from_table",
    "param",
    "read_text",
    "read_toml",
    "record_dtype",
    "specs",
    "to_record",
    "to_table",
    "validate",
]


class ParamError(ValueError):
    """A parameter value or file is invalid; the message names where and why, in one line."""


@dataclass(frozen=True)
class ParamSpec:
    """Metadata of one parameter: unit, meaning, bounds and where its default comes from."""

    unit: str
    doc: str
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False
    source: str = ""
    px4_name: str | None = None
    """PX4-style name under which the MAVLink parameter protocol exposes it (None: not exposed)."""
    choices: tuple[str, ...] = ()
    """For a text parameter: the values it may take."""

    def bounds_text(self) -> str:
        """Human-readable range, e.g. '> 0', '0 .. 60'."""
        if self.min is not None and self.max is not None:
            lo = f"> {self.min:g}" if self.min_exclusive else f">= {self.min:g}"
            return f"{lo} and <= {self.max:g}"
        if self.min is not None:
            return f"> {self.min:g}" if self.min_exclusive else f">= {self.min:g}"
        if self.max is not None:
            return f"<= {self.max:g}"
        return "any finite value"


def param(
    default: Any,
    unit: str,
    doc: str,
    *,
    min: float | None = None,
    max: float | None = None,
    gt: float | None = None,
    source: str = "",
    px4_name: str | None = None,
    choices: tuple[str, ...] = (),
) -> Any:
    """Declare a dataclass field with its metadata (`gt` is an exclusive lower bound;
    `choices` lists the values of a text parameter)."""
    if gt is not None:
        spec = ParamSpec(unit, doc, gt, max, True, source, px4_name, choices)
    else:
        spec = ParamSpec(unit, doc, min, max, False, source, px4_name, choices)
    if isinstance(default, list):
        default = tuple(default)
    return dataclasses.field(default=default, metadata={"spec": spec})


def specs(cls_or_obj: Any) -> dict[str, ParamSpec]:
    """The `ParamSpec` of every field of a parameter dataclass, in declaration order."""
    return {f.name: f.metadata["spec"] for f in dataclasses.fields(cls_or_obj)}


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    # evaluating the annotations costs a millisecond a class; a sweep builds thousands
    return get_type_hints(cls)


def _field_kind(cls: type, name: str) -> tuple[type, int]:
    """(element type, length) of a field: (float, 0) for a float, (float, 3) for a 3-tuple;
    an optional number (`float | None`) is (float, -1)."""
    hint = _hints(cls)[name]
    if hint in (float, int, bool, str):
        return hint, 0
    if set(getattr(hint, "__args__", ())) == {float, type(None)}:
        return float, -1
    args = getattr(hint, "__args__", ())
    if getattr(hint, "__origin__", None) is tuple and args and all(a is float for a in args):
        return float, len(args)
    raise TypeError(f"{cls.__name__}.{name}: unsupported parameter type {hint!r}")


def _check_number(owner: str, name: str, value: Any, kind: type, spec: ParamSpec) -> None:
    where = f"{owner}.{name} = {value!r}"
    if kind is str:
        if not isinstance(value, str) or (spec.choices and value not in spec.choices):
            raise ParamError(f"{where}: must be one of " + ", ".join(map(repr, spec.choices)))
        return
    if kind is bool:
        if not isinstance(value, bool):
            raise ParamError(f"{where}: must be true or false")
        return
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParamError(f"{where}: must be a number ({spec.unit})")
    if kind is int and not float(value).is_integer():
        raise ParamError(f"{where}: must be a whole number")
    if not math.isfinite(value):
        raise ParamError(f"{where}: must be a finite number ({spec.unit})")
    too_low = spec.min is not None and (
        value <= spec.min if spec.min_exclusive else value < spec.min
    )
    too_high = spec.max is not None and value > spec.max
    if too_low or too_high:
        raise ParamError(f"{where}: must be {spec.bounds_text()} ({spec.unit})")


def validate(obj: Any) -> None:
    """Check every field of a parameter dataclass; raise `ParamError` naming the first bad one."""
    cls = type(obj)
    owner = getattr(cls, "SECTION", cls.__name__)
    for f in dataclasses.fields(obj):
        spec: ParamSpec = f.metadata["spec"]
        kind, length = _field_kind(cls, f.name)
        value = getattr(obj, f.name)
        if length < 0:
            if value is not None:
                _check_number(owner, f.name, value, float, spec)
        elif length:
            if not isinstance(value, tuple) or len(value) != length:
                raise ParamError(
                    f"{owner}.{f.name} = {value!r}: must be a list of {length} numbers"
                )
            for i, v in enumerate(value):
                _check_number(owner, f"{f.name}[{i}]", v, float, spec)
        else:
            _check_number(owner, f.name, value, kind, spec)


def _as_float(value: Any) -> Any:
    """TOML integers where floats are expected (mass = 1) become floats; the rest is left
    for validation to judge."""
    if isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def from_table(cls: type, table: Mapping[str, Any], origin: str) -> Any:
    """Build `cls` from a TOML table, rejecting unknown keys (with a suggestion) and bad values.

    `origin` names the table in messages, e.g. ``"params.toml: [vehicle]"``.
    """
    names = [f.name for f in dataclasses.fields(cls)]
    kwargs: dict[str, Any] = {}
    for key, raw in table.items():
        if key not in names:
            near = difflib.get_close_matches(key, names, n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else ""
            raise ParamError(f"{origin}: unknown key '{key}'{hint}")
        kind, length = _field_kind(cls, key)
        if length > 0 and isinstance(raw, list):
            kwargs[key] = tuple(_as_float(v) for v in raw)
        elif kind is float:
            kwargs[key] = _as_float(raw)
        else:
            kwargs[key] = raw
    try:
        return cls(**kwargs)
    except ParamError as exc:
        raise ParamError(f"{origin.split(': [', maxsplit=1)[0]}: {exc}") from None


def to_table(obj: Any) -> dict[str, Any]:
    """The fields of a parameter dataclass as a TOML-ready mapping (tuples become lists)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        out[f.name] = list(value) if isinstance(value, tuple) else value
    return out


_DTYPE_CACHE: dict[type, np.dtype] = {}


def record_dtype(cls: type) -> np.dtype:
    """The numpy structured dtype mirroring a parameter dataclass (bools and ints as float64)."""
    if cls not in _DTYPE_CACHE:
        fields = []
        for f in dataclasses.fields(cls):
            _, length = _field_kind(cls, f.name)
            fields.append((f.name, "f8", (length,)) if length else (f.name, "f8"))
        _DTYPE_CACHE[cls] = np.dtype(fields, align=True)
    return _DTYPE_CACHE[cls]


def to_record(obj: Any) -> np.recarray:
    """A one-element record array holding `obj`'s values, for the compiled kernels (its
    element reads by attribute too: `to_record(p)[0].mass`)."""
    rec = np.zeros(1, dtype=record_dtype(type(obj)))
    for f in dataclasses.fields(obj):
        rec[0][f.name] = getattr(obj, f.name)
    return rec.view(np.recarray)


def read_text(path: str | Path, what: str) -> str:
    """The text of a file; a one-line `ParamError` naming the file (a `what`, e.g. "parameter
    file") when it cannot be read."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ParamError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ParamError(f"{path}: is a directory, not a {what}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParamError(f"{path}: cannot read: {exc}") from None


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file, turning every failure into a one-line `ParamError` naming the file."""
    text = read_text(path, "parameter file")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParamError(f"{path}: not valid TOML: {exc}") from None
