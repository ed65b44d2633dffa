import math

import numpy as np
import pandas as pd
import pytest

from ptm.data.track import Track


def _square_walk() -> pd.DataFrame:
    """Four readings of 'forward 1 m, then turn left a quarter', after a first row with no reading of its own."""
    readings = [(0.0, 0.0, 0.0)] + [(1.0, 0.0, math.pi / 2)] * 4
    poses = [(0.0, 0.0, 0.0), (1.0, 0.0, math.pi / 2), (1.0, 1.0, math.pi), (0.0, 1.0, -math.pi / 2), (0.0, 0.0, 0.0)]
    return pd.DataFrame(
        [(*pose, *reading) for pose, reading in zip(poses, readings)],
        columns=["x", "y", "theta", "odo_dx", "odo_dy", "odo_dtheta"],
    )


def test_odometry_between_composes_the_readings_after_start_up_to_end():
    track = Track.of(_square_walk())
    one = track.odometry_between(0, 1)
    assert (one.x, one.y, one.theta) == pytest.approx((1.0, 0.0, math.pi / 2))
    two = track.odometry_between(0, 2)
    assert (two.x, two.y, math.cos(two.theta)) == pytest.approx((1.0, 1.0, -1.0))
    loop = track.odometry_between(0, 4)  # round the square: back where it started
    assert (loop.x, loop.y, math.cos(loop.theta)) == pytest.approx((0.0, 0.0, 1.0), abs=1e-9)
    back = track.odometry_between(2, 0)  # the start seen from the end: the inverse
    assert (back.x, back.y, math.cos(back.theta)) == pytest.approx((1.0, 1.0, -1.0), abs=1e-9)
    still = track.odometry_between(3, 3)
    assert (still.x, still.y, still.theta) == (0.0, 0.0, 0.0)


def test_a_track_holds_the_frames_poses():
    rows = _square_walk()
    track = Track.of(rows)
    assert len(track) == 5
    pose = track.pose(3)
    assert (pose.x, pose.y, pose.theta) == tuple(rows.loc[3, ["x", "y", "theta"]])
    assert np.array_equal(track.odometry, rows[["odo_dx", "odo_dy", "odo_dtheta"]].to_numpy())
