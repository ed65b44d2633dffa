"""Map-size experiments (Figure 5): vertices in memory, and the share of explored space they cover, as exploration grows."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ptm.experiments.common import Evaluation
from ptm.experiments.context import HouseContext
from ptm.experiments.evaluators import load_method
from ptm.experiments.result import units_frame
from ptm.experiments.spec import ExperimentSpec


def curve_marks(longest: int, marks: int, lengths: list[int]) -> list[int]:
    """Evenly spaced exploration lengths up to `longest`, with the tables' lengths among them."""
    return sorted(set(np.linspace(longest / marks, longest, marks).round().astype(int).tolist()) | set(lengths))


def house_sizes(evaluation: Evaluation, context: HouseContext, spec: ExperimentSpec, marks: list[int]) -> list[dict]:
    """One house's map sizes and coverages at every mark, per sequence and method (each grown step by step by
    its `NavigationMethod.growth`)."""
    rows = []
    for sequence, steps in evaluation.sequences(context):
        growths = {method.id: load_method(method.builder).growth(context, steps, method) for method in spec.methods}
        for index, step in enumerate(steps[: marks[-1]], start=1):
            for growth in growths.values():
                growth.add(step)
            evaluation.advance()
            if index not in marks:
                continue
            for method, growth in growths.items():
                topo = growth.topo
                measures = context.measures(topo, steps[:index])
                rows.append(
                    {
                        "method": method,
                        "length": index,
                        "house": context.name,
                        "sequence": sequence,
                        "vertices": measures["vertices"],
                        "coverage_pct": measures["coverage_pct"],
                        "rooms_without_vertex": measures["rooms_without_vertex"],
                    }
                )
    return rows


def map_size(evaluation: Evaluation, spec: ExperimentSpec, lengths: list[int]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Mean and spread of the vertex count and the coverage at each mark, per method; units: one per sequence.

    SPTM's memory is every `sptm_subsampling`-th frame (and one in round(1/keep_fraction) of that when
    sparsified): its size and coverage follow from the kept frames, without building its shortcuts.
    """
    params = evaluation.params
    marks = curve_marks(params.explore.sequence_length, spec.marks, lengths)
    evaluation.expect(spec.name, params.explore.sequences_per_house * marks[-1], "step")
    frame = pd.DataFrame(evaluation.per_house(house_sizes, spec, marks, by_sequence=True))
    grouped = frame.groupby(["method", "length"], sort=False)
    table = grouped["vertices"].agg(["mean", "std", "min", "max"]).reset_index()
    table = table.rename(
        columns={"mean": "vertices_mean", "std": "vertices_std", "min": "vertices_min", "max": "vertices_max"}
    )
    table["coverage_pct"] = grouped["coverage_pct"].mean().to_numpy()
    table["coverage_min_pct"] = grouped["coverage_pct"].min().to_numpy()
    table["rooms_without_vertex"] = grouped["rooms_without_vertex"].sum().to_numpy()
    table["elimination"] = params.memory.elimination
    units = units_frame(
        [
            {
                "method": row.method,
                "setting": row.length,
                "house": row.house,
                "unit": str(row.sequence),
                "value": float(row.vertices),
            }
            for row in frame.itertuples()
        ]
    )
    return table, units
