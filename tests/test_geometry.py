import math

import numpy as np
import pytest

from ptm.sim.geometry import Pose, wrap_angle


@pytest.mark.parametrize("theta", [0.0, math.pi, -math.pi, 3 * math.pi, -7.5, 100.0])
def test_wrap_angle_lands_in_half_open_interval_and_keeps_direction(theta):
    wrapped = wrap_angle(theta)
    assert -math.pi <= wrapped < math.pi
    assert math.isclose(math.cos(wrapped), math.cos(theta), abs_tol=1e-9)
    assert math.isclose(math.sin(wrapped), math.sin(theta), abs_tol=1e-9)


def test_compose_moves_forward_along_heading():
    pose = Pose(1.0, 2.0, math.pi / 2).compose(Pose(0.25, 0.0, 0.0))
    assert pose.x == pytest.approx(1.0) and pose.y == pytest.approx(2.25)


def test_relative_to_inverts_compose():
    rng = np.random.default_rng(0)
    for _ in range(200):
        origin = Pose(*rng.uniform(-5, 5, 2), rng.uniform(-math.pi, math.pi))
        delta = Pose(*rng.uniform(-2, 2, 2), rng.uniform(-math.pi, math.pi))
        back = origin.compose(delta).relative_to(origin)
        assert back.x == pytest.approx(delta.x) and back.y == pytest.approx(delta.y)
        assert wrap_angle(back.theta - delta.theta) == pytest.approx(0.0, abs=1e-9)


def test_heading_wraps_across_pi_when_turning():
    pose = Pose(0.0, 0.0, math.radians(175)).compose(Pose(0.0, 0.0, math.radians(15)))
    assert pose.theta == pytest.approx(math.radians(-170))
