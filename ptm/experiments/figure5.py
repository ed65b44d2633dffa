"""Figure 5: vertices in memory as the exploration sequence grows, PTM against SPTM."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ptm.config import Params
from ptm.experiments.common import Evaluation
from ptm.memory.ptm_builder import PTMBuilder, vertex_counts

MARKS = 20  # points on the curve


def figure5(params: Params, data_dir: Path) -> pd.DataFrame:
    """Mean and spread of the vertex count at evenly spaced exploration lengths, for both methods."""
    evaluation = Evaluation(params, Path(data_dir))
    longest = params.explore.sequence_length
    marks = sorted(set(np.linspace(longest / MARKS, longest, MARKS).round().astype(int).tolist())
                   | set(params.explore.lengths))
    rows = []
    memory = params.memory
    try:
        for context in evaluation.houses():
            for sequence, steps in evaluation.sequences(context):
                builder = PTMBuilder(context.oracle_reach(), context.oracle_rotation(), memory.shortcut_threshold,
                                     memory.sparsify_threshold, memory.min_gap)
                for length, count in zip(marks, vertex_counts(builder, steps, marks)):
                    rows.append({"method": f"Ours theta_sparsify={memory.sparsify_threshold:g}", "length": length,
                                 "vertices": count, "house": context.name, "sequence": sequence})
                    rows.append({"method": "SPTM", "length": length, "vertices": length,
                                 "house": context.name, "sequence": sequence})
                    stride = max(1, round(1.0 / memory.sptm_keep_fraction))
                    rows.append({"method": f"SPTM p_sparsify={memory.sptm_keep_fraction:g}", "length": length,
                                 "vertices": -(-length // stride), "house": context.name, "sequence": sequence})
    finally:
        evaluation.close()
    frame = pd.DataFrame(rows)
    table = frame.groupby(["method", "length"], sort=False)["vertices"].agg(["mean", "std", "min", "max"])
    table = table.reset_index().rename(columns={"mean": "vertices_mean", "std": "vertices_std",
                                                "min": "vertices_min", "max": "vertices_max"})
    table["components"] = "oracle L, R"
    return table
