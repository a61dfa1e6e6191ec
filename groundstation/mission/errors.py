"""How a bad mission file is reported: one `MissionError` line naming the file, the line and
the key (e.g. "missions/x.toml:14: segment 2 (rectangle): speed: must be a positive number
of m/s up to 30, not -1"), an unknown key with the nearest known one suggested.

tomllib gives no positions, so `TomlLines` finds the line of a table or key in the file's
text; sweep files (`groundstation.sweep.spec`) report their errors with it too.
"""

from __future__ import annotations

import difflib
import re
import tomllib
from collections.abc import Callable
from typing import Any, TypeVar

from common.param_schema import ParamError

__all__ = ["MissionError", "TomlLines", "fail", "key_named", "read_toml", "unknown_key"]

E = TypeVar("E", bound=ValueError)


class MissionError(ValueError):
    """A mission file is invalid; the message names the file, line and key, in one line."""


class TomlLines:
    """Finds the line of a table or key in the file text (tomllib gives no positions)."""

    def __init__(self, text: str) -> None:
        self.lines = text.splitlines()

    def _headers(self, name: str) -> list[int]:
        pattern = re.compile(rf"^\s*\[\[?\s*{re.escape(name)}\s*\]\]?\s*(#.*)?$")
        return [i for i, ln in enumerate(self.lines) if pattern.match(ln)]

    def _header(self, name: str, nth: int = 0) -> int:
        """0-based line of the nth `name` header; for `parent.sub`, of the `sub` table inside
        the nth [[parent]] (not every segment has its [segment.checks])."""
        parent, dot, _ = name.partition(".")
        starts = self._headers(parent if dot else name)
        if nth >= len(starts):
            return -1
        if not dot:
            return starts[nth]
        end = starts[nth + 1] if nth + 1 < len(starts) else len(self.lines)
        inside = [i for i in self._headers(name) if starts[nth] < i < end]
        return inside[0] if inside else -1

    def find(self, table: str | None, key: str | None, nth: int = 0) -> int:
        """1-based line of `key` in the nth `table` (None: top level); 0 if unknown."""
        start = self._header(table, nth) if table else -1
        if table and start < 0:
            return 0
        if key is None:
            return start + 1
        k = re.escape(key)
        key_re = re.compile(rf"""^\s*(?:{k}|"{k}"|'{k}')\s*=""")  # bare or quoted
        for i in range(start + 1, len(self.lines)):
            ln = self.lines[i]
            if re.match(r"^\s*\[", ln) and not (table and ln.strip().startswith(f"[{table}.")):
                break
            if key_re.match(ln):
                return i + 1
        return start + 1 if table else 0


def read_toml(
    text: str, source: str, error: type[E]
) -> tuple[dict[str, Any], Callable[[str | None, str | None, str], E]]:
    """A file's TOML `text` (invalid TOML raised as `error`, naming its line) and its
    `fail(table, key, message)`: the `error` "source:line: table.key: message" (the line
    found in the text; left out when unknown)."""
    lines = TomlLines(text)

    def fail_in(table: str | None, key: str | None, message: str) -> E:
        line = lines.find(table, key)
        where = ".".join(p for p in (table, key) if p) or "file"
        return error(f"{source}:{line}: {where}: {message}" if line else f"{source}: {message}")

    try:
        return tomllib.loads(text), fail_in
    except tomllib.TOMLDecodeError as exc:
        line = re.search(r"line (\d+)", str(exc))
        where = f"{source}:{line.group(1)}" if line else source
        raise error(f"{where}: not valid TOML: {exc}") from None


def fail(source: str, line: int, where: str, message: str) -> MissionError:
    """The error "source:line: where: message" (without the line when it is 0, unknown)."""
    loc = f"{source}:{line}" if line else source
    return MissionError(f"{loc}: {where}: {message}")


def unknown_key(key: str, known: tuple[str, ...] | list[str]) -> str:
    """Why `key` is refused, with the nearest of `known` suggested."""
    near = difflib.get_close_matches(key, list(known), n=1)
    return f"unknown key '{key}'" + (f" (did you mean '{near[0]}'?)" if near else "")


def key_named(exc: ParamError) -> str | None:
    """The key a table's `ParamError` is about (to find its line), if it names one."""
    found = re.search(r"(?:key '|\.)(\w+)", str(exc))
    return found.group(1) if found else None
