"""Map-size experiments (Figure 5): vertices in memory, and the share of explored space they cover, as exploration grows."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from ptm.experiments.common import Evaluation
from ptm.experiments.context import HouseContext
from ptm.experiments.evaluators import load_method
from ptm.experiments.result import Outcome, units_frame
from ptm.experiments.spec import MapSizeSpec

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def curve_marks(longest: int, marks: int, lengths: list[int]) -> list[int]:
    """Evenly spaced exploration lengths up to `longest`, with the tables' lengths among them."""
    return sorted(set(np.linspace(longest / marks, longest, marks).round().astype(int).tolist()) | set(lengths))


def house_sizes(evaluation: Evaluation, context: HouseContext, spec: MapSizeSpec, marks: list[int]) -> list[dict]:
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


def map_size(evaluation: Evaluation, spec: MapSizeSpec, lengths: list[int]) -> Outcome:
    """Mean and spread of the vertex count and the coverage at each mark, per method; units: one per sequence.

    SPTM's memory is every `memory.sptm.subsampling`-th frame (and one in round(1/keep_fraction) of that when
    sparsified): its size and coverage follow from the kept frames, without building its shortcuts.
    """
    params = evaluation.params
    marks = curve_marks(params.explore.sequence_length, spec.marks, lengths)
    evaluation.expect(spec.name, params.explore.sequences_per_house * marks[-1], "step")
    frame = pd.DataFrame(evaluation.per_house(house_sizes, spec, marks, by_sequence=True).rows)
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
    figure = map_size_figure(table, spec, evaluation.label_for(spec.methods[0].oracles))
    return Outcome(table, units, {f"{spec.name}.png": figure})


def map_size_figure(table: pd.DataFrame, spec: MapSizeSpec, components: str) -> Figure:
    """Figure 5: vertices (log scale, +-1 std) and coverage against exploration length, one line per method
    (labelled as the spec labels it); `components` names what built the maps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (axes, cover) = plt.subplots(1, 2, figsize=(11, 4), dpi=110)
    labels = {method.id: method.label for method in spec.methods}
    for method, rows in table.groupby("method", sort=False):
        label = labels[str(method)]
        (line,) = axes.plot(rows["length"], rows["vertices_mean"], marker="o", markersize=3, label=label)
        if rows["vertices_std"].notna().any():
            axes.fill_between(
                rows["length"],
                rows["vertices_mean"] - rows["vertices_std"].fillna(0),
                rows["vertices_mean"] + rows["vertices_std"].fillna(0),
                alpha=0.2,
            )
        cover.plot(rows["length"], rows["coverage_pct"], marker="o", markersize=3, color=line.get_color(), label=label)
    axes.set_xlabel("exploration length (steps)")
    axes.set_ylabel("vertices in memory")
    axes.set_yscale("log")
    axes.set_title(spec.title)
    axes.legend(fontsize=8)
    cover.set_xlabel("exploration length (steps)")
    cover.set_ylabel("coverage (%)")
    cover.set_title("explored places with a vertex within the localization radius")
    figure.suptitle(f"{components}; elimination: {table['elimination'].iloc[0]}", fontsize=9)
    figure.tight_layout(rect=(0, 0, 1, 0.95))
    return figure
