"""The thrust per count learned in flight, and the land detector doubted in the air:
`bridge.hover` on its own, sample by sample."""

from __future__ import annotations

import pytest

from bridge.hover import AIRBORNE, LANDED_PERSIST, HoverLearning, ThrustRatio

WEIGHT = 7.0  # [N] the model's hover thrust
DT = 0.025


def learning(ground: float = 0.0) -> HoverLearning:
    hover = HoverLearning(ThrustRatio(WEIGHT))
    hover.ground = ground
    return hover


def test_a_ratio_outside_its_bounds_is_not_the_vehicle_modelled():
    with pytest.raises(ValueError, match="not the vehicle the model describes"):
        ThrustRatio(WEIGHT, 1.7)
    assert ThrustRatio(WEIGHT, 1.2).value == pytest.approx(1.2)


def test_the_ratio_settles_on_what_the_imu_says():
    ratio = ThrustRatio(WEIGHT)
    for _ in range(round(20.0 / DT)):  # ten time constants
        ratio.update(1.14 * WEIGHT, WEIGHT, DT)  # 14 % more thrust than the counts give
    assert ratio.value == pytest.approx(1.14, rel=1e-3)
    for _ in range(round(20.0 / DT)):
        ratio.update(3.0 * WEIGHT, WEIGHT, DT)
    assert ratio.value == 1.6  # bounded


def test_it_learns_only_in_the_air_with_the_thrust_above_idle():
    hover = learning(ground=5.0)
    hover.learn(WEIGHT, 1.2 * WEIGHT, WEIGHT, 5.0 + AIRBORNE, DT)  # on the ground
    hover.learn(0.2 * WEIGHT, 0.3 * WEIGHT, WEIGHT, 7.0, DT)  # near idle
    hover.learn(WEIGHT, 1.2 * WEIGHT, WEIGHT, 7.0, None)  # no new sample
    assert hover.ratio.samples == 0
    hover.learn(WEIGHT, 1.2 * WEIGHT, WEIGHT, 7.0, DT)
    assert hover.ratio.samples == 1 and hover.ratio.value > 1.0


def test_a_landing_claimed_in_the_air_is_doubted_until_it_has_held():
    hover = learning()
    doubted = [hover.landing_doubted(True, True, 1.0, 0.0, DT) for _ in range(200)]
    held = round(LANDED_PERSIST / DT)
    assert all(doubted[: held - 1]) and not any(doubted[held:])


def test_a_landing_on_the_ground_or_while_moving_is_taken_at_once():
    hover = learning()
    assert not hover.landing_doubted(True, True, AIRBORNE, 0.0, DT)  # low: the ground
    assert not hover.landing_doubted(True, True, 1.0, -0.5, DT)  # moving: not a hover


def test_a_claim_interrupted_starts_again():
    hover = learning()
    for _ in range(round(2.5 / DT)):
        assert hover.landing_doubted(True, True, 1.0, 0.0, DT)
    assert not hover.landing_doubted(False, False, 1.0, 0.0, DT)  # the claim lapses
    for _ in range(round(2.5 / DT)):
        assert hover.landing_doubted(True, True, 1.0, 0.0, DT)


def test_a_landing_taken_in_the_air_forgets_what_the_ground_taught():
    hover = learning()
    for _ in range(40):
        hover.learn(WEIGHT, 1.05 * WEIGHT, WEIGHT, 1.0, DT)
    before = hover.ratio.value
    assert not hover.landing_doubted(False, True, 1.0, 0.0, DT)  # contact: the claim begins
    while hover.landing_doubted(True, True, 1.0, 0.0, DT):
        hover.learn(WEIGHT, 0.6 * WEIGHT, WEIGHT, 1.0, DT)  # the ground pushes
    assert hover.ratio.value == pytest.approx(before)
