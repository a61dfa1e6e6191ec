"""Bad bytes, seeded and bounded (#12): random datagrams, mutated frames and frames with
absurd values at the MAVLink endpoint of the simulated vehicle and of the bridge, and
damaged tlogs at the reader. Nothing escapes, every input is counted, and the vehicle still
answers. `python -m bench.fuzz_parsers` runs 100,000 inputs per parser, from any seed.

The draws here come from one fixed seed (`CI_SEED`, whatever the profile), so that a failure
in CI comes from the change, not from the draw (with the pinned hypothesis: another version
draws otherwise). Boundary values are not left to the draw: tests/autopilot/test_boundaries.py
sends them all."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from common.mavlink.tlog import TlogReader
from tests.fuzzing import (
    bridge_rig,
    mavlink_inputs,
    mutated,
    serial_inputs,
    sim_rig,
    tlog_bytes,
)

CI_SEED = 25
"""The seed of every draw in CI."""
SHORT = settings(
    max_examples=400,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@pytest.mark.parametrize("make", [sim_rig, bridge_rig], ids=["sim", "bridge"])
def test_an_endpoint_takes_bad_bytes_counts_them_and_still_answers(make):
    rig = make()
    try:

        @seed(CI_SEED)
        @SHORT
        @given(mavlink_inputs())
        def feed(data: bytes) -> None:
            rig.feed(data)

        feed()
        c = rig.endpoint.counters
        assert rig.inputs >= 400 and rig.uncounted == 0 and c.faults == 0
        assert c.bad_packets > 50 and c.received > 50 and c.refused > 0
        assert rig.answers()
    finally:
        rig.close()


def test_the_bridge_takes_a_noisy_serial_line_and_still_answers():
    rig = bridge_rig()
    try:

        @seed(CI_SEED)
        @SHORT
        @given(serial_inputs())
        def feed(data: bytes) -> None:
            rig.feed_serial(data)

        feed()
        assert rig.line is not None
        line = rig.line
        # until the line has carried it all, beside the LLP's own replies (57600 baud)
        line.run(2.0 + 3.0 * rig.serial_bytes / 5760, each=lambda _: rig.endpoint.tick())
        assert line.link.counters.bytes_in > rig.serial_bytes
        parsed = line.link.parser.counters  # every byte the line carried is accounted for
        assert parsed.garbage_bytes > 0 and parsed.crc_errors > 0 and parsed.length_errors > 0
        assert parsed.messages > 400
        assert rig.endpoint.counters.faults == 0 and rig.answers()
    finally:
        rig.close()


@seed(CI_SEED)
@SHORT
@given(tlog_bytes() | mutated(tlog_bytes()) | st.binary(max_size=2000))
def test_the_tlog_reader_reads_what_it_can_of_any_bytes(data):
    reader = TlogReader(data)
    records = list(reader)
    frames = list(TlogReader(data).frames())
    assert len(frames) == len(records)  # both readers agree on every packet
    read = sum(8 + len(r.msg.get_msgbuf()) for r in records)
    assert read + reader.skipped_bytes <= len(data)
