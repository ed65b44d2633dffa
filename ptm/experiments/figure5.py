"""Figure 5: vertices in memory (and the share of explored space they cover) as exploration grows, PTM and SPTM."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ptm.config import Params
from ptm.data.observations import Step
from ptm.experiments.common import Evaluation, ptm_builder
from ptm.memory.graph import TopoMap

MARKS = 20  # points on the curve


def figure5(params: Params, data_dir: Path, progress: bool = False) -> pd.DataFrame:
    """Mean and spread of the vertex count and the coverage at evenly spaced exploration lengths, both methods.

    SPTM's memory is every `sptm_subsampling`-th frame (and one in round(1/p) of that when sparsified):
    its size and coverage follow from the kept frames, without building its shortcuts.
    """
    evaluation = Evaluation(params, Path(data_dir), progress=progress)
    longest = params.explore.sequence_length
    marks = sorted(set(np.linspace(longest / MARKS, longest, MARKS).round().astype(int).tolist())
                   | set(params.explore.lengths))
    rows = []
    memory = params.memory
    strides = {"SPTM": memory.sptm_subsampling,
               f"SPTM p_sparsify={memory.sptm_keep_fraction:g}":
                   memory.sptm_subsampling * max(1, round(1.0 / memory.sptm_keep_fraction))}
    ours = f"Ours theta_sparsify={params.theta.sparsify:g}"
    evaluation.expect("figure5", params.explore.sequences_per_house * marks[-1], "step")
    try:
        for context in evaluation.houses():
            for sequence, steps in evaluation.sequences(context):
                builder = ptm_builder(context, params.theta.shortcut, params.theta.sparsify)
                for index, step in enumerate(steps[: marks[-1]], start=1):
                    builder.add(step)
                    evaluation.advance()
                    if index not in marks:
                        continue
                    maps = {ours: builder.topo}
                    maps.update({method: frames_map(steps[:index], stride) for method, stride in strides.items()})
                    for method, topo in maps.items():
                        measures = context.measures(topo, steps[:index])
                        rows.append({"method": method, "length": index, "house": context.name, "sequence": sequence,
                                     "vertices": measures["vertices"], "coverage_pct": measures["coverage_pct"],
                                     "rooms_without_vertex": measures["rooms_without_vertex"]})
    finally:
        evaluation.close()
    frame = pd.DataFrame(rows)
    grouped = frame.groupby(["method", "length"], sort=False)
    table = grouped["vertices"].agg(["mean", "std", "min", "max"]).reset_index()
    table = table.rename(columns={"mean": "vertices_mean", "std": "vertices_std", "min": "vertices_min",
                                  "max": "vertices_max"})
    table["coverage_pct"] = grouped["coverage_pct"].mean().to_numpy()
    table["coverage_min_pct"] = grouped["coverage_pct"].min().to_numpy()
    table["rooms_without_vertex"] = grouped["rooms_without_vertex"].sum().to_numpy()
    table["elimination"] = memory.elimination
    table["components"] = evaluation.label
    return table


def frames_map(steps: list[Step], stride: int) -> TopoMap:
    """A map of every `stride`-th frame's observation, without edges (for size and coverage only)."""
    topo = TopoMap("sptm")
    for index in range(0, len(steps), stride):
        topo.add_vertex(index, steps[index].observation)
    return topo
