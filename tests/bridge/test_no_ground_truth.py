"""The bridge's vehicle is a real one: it has its estimate only, no ground truth to send."""

from autopilot.commands import CommandArgs
from common.mavlink.dialect import mavlink
from tests.bridge.flight import Flight


def test_the_bridge_refuses_the_ground_truth_it_does_not_have():
    flight = Flight()
    try:
        hil = mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
        assert not flight.ep.telemetry.can_build(hil)
        for command in (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_REQUEST_MESSAGE):
            msg = mavlink.MAVLink_command_long_message(1, 1, command, 0, hil, 20_000, 0, 0, 0, 0, 0)
            outcome = flight.ep.commands.handle(CommandArgs.from_msg(msg), None)
            assert outcome is not None and outcome.result == mavlink.MAV_RESULT_UNSUPPORTED
    finally:
        flight.close()
