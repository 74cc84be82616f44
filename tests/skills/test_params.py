"""Skill parameters: units, ranges and bad values give clear errors naming the field."""

from __future__ import annotations

import numpy as np
import pytest

from routing.errors import ConfigError
from routing.tree.registry import load_skills


@pytest.fixture(scope="module")
def skills():
    return load_skills()


def test_all_paper_skills_are_registered(skills):
    for name in ("RobustGrasp", "ParallelToV", "FollowWhileHolding", "ShapeFollow",
                 "VToParallel", "PlaceOnFixture", "MoveTo", "OpenHand", "InContact",
                 "CableLost"):
        assert name in skills


def test_speed_outside_the_paper_range_is_rejected_with_the_field(skills):
    with pytest.raises(ConfigError, match=r"speed_m_s.*above the maximum 0.1"):
        skills["FollowWhileHolding"](speed_m_s=0.2)
    with pytest.raises(ConfigError, match=r"speed_m_s.*below the minimum 0.025"):
        skills["FollowWhileHolding"](speed_m_s="1 cm/s")
    f = skills["FollowWhileHolding"](speed_m_s="50 mm/s")
    assert f.params["speed_m_s"] == pytest.approx(0.05)


def test_gripping_angle_limits_and_units(skills):
    with pytest.raises(ConfigError, match="theta_max_deg"):
        skills["ParallelToV"](theta_max_deg=120)
    p = skills["ParallelToV"](default_theta_deg="0.5 rad")
    assert p.params["default_theta_deg"] == pytest.approx(np.rad2deg(0.5))


def test_zero_direction_is_a_clear_error():
    from skills.base import unit

    with pytest.raises(ConfigError, match=r"FollowWhileHolding.direction: expected a non-zero"):
        unit([0.0, 0.0, 0.0], "FollowWhileHolding.direction")
    assert np.allclose(unit([0.0, 2.0, 0.0], "d"), [0, 1, 0])


def test_unknown_parameter_lists_the_valid_ones(skills):
    with pytest.raises(ConfigError, match="valid: .*f_grip_n"):
        skills["RobustGrasp"](grip=1.0)
