"""Every numeric key of a mission, written as NaN, an infinity, 1e300 or -1e300, gets the
one-line error naming the file, its line and the key, at once (#12: a hover of 1e300 s once
hung `check`, a rectangle of 1e300 m ended in an OverflowError)."""

import re
import signal
from pathlib import Path

import pytest

from groundstation.mission.schema import MissionError, parse_mission

TEMPLATE = Path(__file__).resolve().parents[1] / "data" / "every_field.toml"
EXTREMES = ("nan", "inf", "-inf", "1e300", "-1e300")
NUMBER = r"-?\d+(?:\.\d+)?"
SCALAR = re.compile(rf"^(\s*)(\w+)(\s*=\s*)({NUMBER})\s*$")
VECTOR = re.compile(rf"^(\s*)(\w+)(\s*=\s*)\[({NUMBER}(?:\s*,\s*{NUMBER})*)\]\s*$")


def _variants() -> list[tuple[int, str, str, str]]:
    """(line, key, extreme, mission text) for every numeric value of the template."""
    lines = TEMPLATE.read_text().splitlines()
    out = []
    for i, line in enumerate(lines):
        if m := SCALAR.match(line):
            writes = [f"{m[1]}{m[2]}{m[3]}{{}}"]
        elif m := VECTOR.match(line):
            items = [s.strip() for s in m[4].split(",")]
            writes = [
                f"{m[1]}{m[2]}{m[3]}[" + ", ".join([*items[:k], "{}", *items[k + 1 :]]) + "]"
                for k in range(len(items))
            ]
        else:
            continue
        for write in writes:
            for x in EXTREMES:
                text = "\n".join([*lines[:i], write.format(x), *lines[i + 1 :]])
                out.append((i + 1, m[2], x, text))
    return out


VARIANTS = _variants()


def test_the_template_is_valid_and_every_number_is_varied():
    parse_mission(TEMPLATE.read_text(), "every_field.toml")
    keys = {key for _, key, _, _ in VARIANTS}
    assert len(VARIANTS) >= 40 * len(EXTREMES)
    assert {"duration", "length", "width", "radius", "period", "laps", "to", "seed"} <= keys


def _alarm(signum, frame):
    raise TimeoutError("no answer within 10 s")


@pytest.mark.parametrize(
    ("line", "key", "extreme", "text"),
    VARIANTS,
    ids=[f"{line}-{key}={x}" for line, key, x, _ in VARIANTS],
)
def test_an_extreme_value_is_refused_naming_its_line_and_key(line, key, extreme, text):
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(10)  # a hang fails the test instead of hanging the suite
    try:
        with pytest.raises(MissionError) as info:
            parse_mission(text, "every_field.toml")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"every_field.toml:{line}:"), msg
    assert key in msg, msg
