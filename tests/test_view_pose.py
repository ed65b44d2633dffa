"""Where an observation is read from: the lattice node nearest the agent, facing its heading bin."""

import math

import numpy as np
import pytest

from ptm.data.lattice import Lattice
from ptm.learn.embeddings import EmbeddingTable


def test_the_view_pose_is_the_nearest_node_facing_the_heading_bin_and_reads_the_same_observation():
    lattice = Lattice(0.25, np.array([[0.0, 0.0], [0.25, 0.0], [0.0, 0.25], [0.25, 0.25]]))
    table = EmbeddingTable(lattice, np.zeros((4, 64, 2), np.float16))
    # (0.2, 0.05) lies 0.07 m from (0.25, 0) and 0.21 m from (0, 0); 0.1 rad is 1.02 bins of 2 pi / 64
    here = table.view_pose(0.2, 0.05, 0.1)
    assert (here.x, here.y) == (0.25, 0.0) and here.theta == pytest.approx(2 * math.pi / 64)
    # (0.1, 0.2) lies 0.11 m from (0, 0.25) and 0.16 m from (0.25, 0.25); -3.1 rad is -31.6 bins: bin 32, facing -x
    there = table.view_pose(0.1, 0.2, -3.1)
    assert (there.x, there.y) == (0.0, 0.25)
    assert (math.cos(there.theta), math.sin(there.theta)) == pytest.approx((-1.0, 0.0), abs=1e-12)
    for pose, (x, y, theta) in ((here, (0.2, 0.05, 0.1)), (there, (0.1, 0.2, -3.1))):
        assert table.request(pose.x, pose.y, pose.theta) == table.request(x, y, theta)
