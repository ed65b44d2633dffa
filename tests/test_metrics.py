"""Episode measures against values worked out by hand (Anderson et al., 2018's SPL; our soft SPL's progress)."""

import pytest

from ptm.nav import metrics


def test_success_is_within_the_radius_inclusive():
    assert metrics.success(0.5, 0.5)
    assert not metrics.success(0.5001, 0.5)
    assert metrics.success(0.0, 0.5)


@pytest.mark.parametrize(
    "succeeded, shortest, travelled, expected",
    [
        (True, 4.0, 5.0, 0.8),  # 4 / max(5, 4)
        (True, 4.0, 4.0, 1.0),
        (True, 4.0, 3.0, 1.0),  # ended within the radius before the shortest path's end: 4 / max(3, 4), not 4 / 3
        (False, 4.0, 5.0, 0.0),  # a failure scores nothing however short its path
        (True, 2.0, 10.0, 0.2),
    ],
)
def test_spl_divides_the_shortest_path_by_the_longer_of_the_two(succeeded, shortest, travelled, expected):
    assert metrics.spl(succeeded, shortest, travelled) == pytest.approx(expected)


@pytest.mark.parametrize(
    "start, final, shortest, travelled, expected",
    [
        (4.0, 1.0, 4.0, 8.0, 0.375),  # progress 1 - 1/4 = 0.75, times 4 / max(8, 4)
        (4.0, 0.0, 4.0, 4.0, 1.0),
        (4.0, 6.0, 4.0, 5.0, 0.0),  # ended farther than it started: no progress, not negative
        (5.0, 2.5, 4.0, 2.0, 0.5),  # progress 0.5 over the start distance; 4 / max(2, 4) = 1
    ],
)
def test_soft_spl_weights_progress_like_spl(start, final, shortest, travelled, expected):
    assert metrics.soft_spl(start, final, shortest, travelled) == pytest.approx(expected)
