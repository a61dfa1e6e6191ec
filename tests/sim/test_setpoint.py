"""The setpoint record's constructors."""

import math

import numpy as np
import pytest

from sim.setpoint import KIND_LOCAL, SETPOINT_DTYPE, as_setpoint, empty_setpoint, local_setpoint


def field_by_field(pos, vel, acc, yaw, yaw_rate) -> np.ndarray:
    sp = empty_setpoint()
    sp["kind"] = KIND_LOCAL
    for name, value in (("pos", pos), ("vel", vel), ("acc", acc)):
        if value is not None:
            sp[name] = value
    for name, value in (("yaw", yaw), ("yaw_rate", yaw_rate)):
        if value is not None:
            sp[name] = value
    return sp


@pytest.mark.parametrize(
    "args",
    [
        ((1.0, -2.0, 3.5), (0.5, 0.0, -0.0), (0.0, 0.1, 9.0), 0.3, -1.2),
        ((1.0, 2.0, 3.0), None, None, None, None),
        (None, np.array([0.5, math.nan, 1.0]), None, -math.pi, None),
        (None, None, [0.0, 0.0, -1.0], None, 0.7),
    ],
)
def test_a_local_setpoint_is_the_record_its_fields_make(args) -> None:
    sp = local_setpoint(*args)
    assert sp.dtype == SETPOINT_DTYPE and sp.shape == (1,)
    assert sp.tobytes() == field_by_field(*args).tobytes()  # NaNs and zeros' signs too
    as_setpoint(sp)["yaw"] = 1.0  # its own memory, writable
    assert sp["yaw"][0] == 1.0


def test_a_vector_of_another_length_is_refused() -> None:
    with pytest.raises(ValueError, match="3 components"):
        local_setpoint(pos=(1.0, 2.0))
