"""The SPTM baseline's graph (Savinov et al., 2018), built the way SPTM's published code builds it.

- Memory: every `subsampling`-th exploration frame (SPTM's MEMORY_SUBSAMPLING = 4), each vertex holding
  its narrow forward view (cut from the panorama by `narrow_view`); consecutive entries are joined.
- Uniform sparsification for Table 1's "p_sparsify" keeps one memory entry in round(1/p) before the
  shortcuts are computed (our reading of "the graph of SPTM is also sparsified uniformly").
- Shortcuts: the retrieval scores between memory entries, symmetrised ((s_ij + s_ji) / 2) and smoothed
  by the median over the diagonal window s_{i+d, j+d}, |d| <= `window` (SPTM's SHORTCUT_WINDOW = 10,
  counted in memory entries, truncated at the ends); of the pairs more than `min_gap` entries apart
  (MIN_SHORTCUT_DISTANCE = 5), the top N = `shortcuts_per_vertex` x memory size are kept (SPTM keeps
  its top 2000 for memories of about 2500 frames), not those above a fixed threshold.
- Edge metrics come from odometry like PTM's so both maps share one type; SPTM's navigator never
  reads them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from ptm.data.observations import Step
from ptm.memory.graph import TopoMap
from ptm.models.components import Reachability
from ptm.sim.geometry import Pose


def score_matrix(reach: Reachability, steps: list[Step]) -> np.ndarray:
    """L between every pair of the steps' observations."""
    observations = [step.observation for step in steps]
    return np.stack([reach.scores(observation, observations) for observation in observations])


def smoothed(scores: np.ndarray, window: int) -> np.ndarray:
    """Median of each score over the diagonal window (i + d, j + d), |d| <= window, truncated at the ends."""
    if window <= 0:
        return scores.copy()
    n = len(scores)
    out = np.empty_like(scores, dtype=np.float64)
    for offset in range(-(n - 1), n):
        rows = np.arange(max(0, -offset), min(n, n - offset))
        values = pd.Series(scores[rows, rows + offset])
        out[rows, rows + offset] = values.rolling(2 * window + 1, center=True, min_periods=1).median().to_numpy()
    return out


def top_pairs(quality: np.ndarray, min_gap: int, count: int) -> list[tuple[int, int]]:
    """Pairs (a, b), b - a > min_gap, whose quality is at least the count-th largest (SPTM's sieve)."""
    a, b = np.triu_indices(len(quality), k=min_gap + 1)
    if count <= 0 or not len(a):
        return []
    values = quality[a, b]
    threshold = np.partition(values, len(values) - min(count, len(values)))[len(values) - min(count, len(values))]
    chosen = values >= threshold
    return list(zip(a[chosen].tolist(), b[chosen].tolist()))


@dataclass
class SPTMBuilder:
    """Builds SPTM's graph from a whole exploration sequence."""

    reach: Reachability
    subsampling: int = 4
    shortcuts_per_vertex: float = 0.8
    min_gap: int = 5
    window: int = 10
    keep_fraction: float = 1.0
    narrow_view: Callable[[np.ndarray], np.ndarray] | None = None

    def build(self, steps: list[Step]) -> TopoMap:
        """The graph over SPTM's memory of the steps (subsampled, then uniformly sparsified)."""
        stride = self.subsampling * max(1, round(1.0 / self.keep_fraction))
        kept = list(range(0, len(steps), stride))
        topo = TopoMap(
            "sptm",
            info={
                "subsampling": self.subsampling,
                "shortcuts_per_vertex": self.shortcuts_per_vertex,
                "min_gap": self.min_gap,
                "window": self.window,
                "keep_fraction": self.keep_fraction,
                "steps": len(steps),
            },
        )
        memory = [steps[index] for index in kept]
        raw = score_matrix(self.reach, memory)
        quality = smoothed((raw + raw.T) / 2.0, self.window)
        since, previous = Pose(0.0, 0.0, 0.0), None
        for index, step in enumerate(steps):
            if index > 0:
                since = since.compose(step.odometry)
            topo.represents[index] = kept[min(len(kept) - 1, (index + stride // 2) // stride)]
            if index % stride:
                continue
            observation = step.observation
            if self.narrow_view is not None and observation.panorama is not None:
                observation = replace(observation, panorama=self.narrow_view(observation.panorama))
            topo.add_vertex(index, observation)
            if previous is not None:
                position = len(topo) - 1
                topo.add_edge(previous, index, since, raw[position - 1, position], "temporal")
            previous, since = index, Pose(0.0, 0.0, 0.0)
        for a, b in top_pairs(quality, self.min_gap, round(self.shortcuts_per_vertex * len(kept))):
            if not topo.graph.has_edge(kept[a], kept[b]):
                topo.add_edge(kept[a], kept[b], Pose(0.0, 0.0, 0.0), quality[a, b], "shortcut")
        topo.info["shortcuts"] = sum(1 for *_, data in topo.edges() if data["kind"] == "shortcut")
        return topo
