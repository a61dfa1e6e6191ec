"""Another revision of this repository, checked out beside the working tree for a benchmark
that compares the two: `with checkout("53abfd3") as root:` runs code with PYTHONPATH=root."""

from __future__ import annotations

import subprocess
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
