"""The SPTM baseline's graph (Savinov et al., 2018), built the way SPTM builds it.

Every observation of the exploration sequence is a vertex, holding its narrow forward view (cut from
the panorama by `narrow_view`);
consecutive ones are joined by temporal edges. A shortcut joins i and j when |i - j| > min_gap and
the retrieval score, smoothed by the median over a temporal window (L(O_{i+d}, O_{j+d}) for
d in [-w, w]), exceeds the shortcut threshold. Uniform sparsification keeps one vertex in round(1/p)
(Table 1's p_sparsify = 0.2 keeps every fifth), joins consecutive survivors temporally and applies
the same shortcut rule among them. The edge metrics come from odometry like PTM's so both maps share
one type, but SPTM's navigator never reads them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np
from scipy.ndimage import median_filter

from ptm.data.observations import Step
from ptm.memory.graph import TopoMap
from ptm.models.components import Reachability
from ptm.sim.geometry import Pose


def score_matrix(reach: Reachability, steps: list[Step]) -> np.ndarray:
    """L between every pair of the steps' observations."""
    observations = [step.observation for step in steps]
    return np.stack([reach.scores(observation, observations) for observation in observations])


def smoothed(scores: np.ndarray, window: int) -> np.ndarray:
    """Median of each score over the diagonal window (i + d, j + d), |d| <= window."""
    if window <= 0:
        return scores
    footprint = np.eye(2 * window + 1, dtype=bool)
    return median_filter(scores, footprint=footprint, mode="nearest")


@dataclass
class SPTMBuilder:
    """Builds SPTM's graph from a whole exploration sequence."""

    reach: Reachability
    shortcut_threshold: float = 0.95
    min_gap: int = 5
    window: int = 2
    keep_fraction: float = 1.0
    narrow_view: Callable[[np.ndarray], np.ndarray] | None = None

    def build(self, steps: list[Step]) -> TopoMap:
        """The graph over the steps (every one, or the uniformly sparsified subset)."""
        stride = max(1, round(1.0 / self.keep_fraction))
        kept = list(range(0, len(steps), stride))
        topo = TopoMap("sptm", info={"shortcut_threshold": self.shortcut_threshold, "min_gap": self.min_gap,
                                     "window": self.window, "keep_fraction": self.keep_fraction, "steps": len(steps)})
        scores = smoothed(score_matrix(self.reach, steps), self.window)
        since = Pose(0.0, 0.0, 0.0)
        previous = None
        for index, step in enumerate(steps):
            if index > 0:
                since = since.compose(step.odometry)
            if index % stride:
                continue
            observation = step.observation
            if self.narrow_view is not None and observation.panorama is not None:
                observation = replace(observation, panorama=self.narrow_view(observation.panorama))
            topo.add_vertex(index, observation)
            if previous is not None:
                topo.add_edge(previous, index, since, scores[previous, index], "temporal")
            previous, since = index, Pose(0.0, 0.0, 0.0)
        sub = scores[np.ix_(kept, kept)]
        gaps = np.abs(np.subtract.outer(kept, kept))
        for a, b in zip(*np.nonzero(np.triu((sub > self.shortcut_threshold) & (gaps > self.min_gap)))):
            i, j = kept[a], kept[b]
            if not topo.graph.has_edge(i, j):
                topo.add_edge(i, j, Pose(0.0, 0.0, 0.0), sub[a, b], "shortcut")
        topo.info["shortcuts"] = sum(1 for *_, data in topo.edges() if data["kind"] == "shortcut")
        return topo
