"""Another revision of this repository, checked out beside the working tree for a benchmark
that compares the two: `with checkout("53abfd3") as root:` runs code with PYTHONPATH=root,
and `measure(root, script, args)` runs a bench's worker script there in a fresh interpreter."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
"""The working tree's root."""


@contextmanager
def checkout(rev: str) -> Iterator[Path]:
    """A detached git worktree of `rev` in a temporary directory, removed afterwards."""
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base), rev],
            check=True,
            capture_output=True,
        )
        try:
            yield base
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)],
                check=False,
                capture_output=True,
            )


def environment(code: Path) -> dict[str, str]:
    """This process's environment, with the code under `code` first on the path and
    PYTHONDONTWRITEBYTECODE removed, so that bytecode is kept as a user's Python keeps it
    (with the shell's set, the checkout's modules would be compiled at every start: about
    40 ms of `fly`)."""
    env = dict(os.environ, PYTHONPATH=str(code))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def measure(code: Path, script: Path, args: list[str], timeout: float) -> dict[str, float]:
    """Run `script` with `args` in a fresh interpreter on the code under `code`; the JSON
    object its last line prints (SystemExit naming `args` and the code, if it failed)."""
    done = subprocess.run(
        [sys.executable, str(script), *args],
        env=environment(code),
        cwd=code,
        capture_output=True,
        text=True,
        check=False,
        timeout=timeout,
    )
    if done.returncode:
        raise SystemExit(f"{' '.join(args)} on {code}: {done.stderr.strip()[-2000:]}")
    return dict(json.loads(done.stdout.splitlines()[-1]))
