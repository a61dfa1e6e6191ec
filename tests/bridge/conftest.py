"""The bridge tests' fixtures."""

from __future__ import annotations

import pytest

from tests.bridge.flight import Flight


@pytest.fixture
def flights():
    made: list[Flight] = []

    def make(**kwargs) -> Flight:
        made.append(Flight(**kwargs))
        return made[-1]

    yield make
    for f in made:
        f.close()
