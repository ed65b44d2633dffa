"""Map pictures (Figure 4): the maps each method builds from one exploration sequence, over the floor plan,
and sample panoramas of the house (what the agent sees)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ptm.data.obs_store import ObservationStore
from ptm.experiments.common import Evaluation, method_maps
from ptm.experiments.context import HouseContext
from ptm.experiments.result import units_frame
from ptm.experiments.spec import ExperimentSpec

SAMPLE_PANORAMAS = 3


def panoramas_figure(store: ObservationStore, house: str, count: int = SAMPLE_PANORAMAS):
    """`count` panoramas of the house at evenly spaced lattice nodes."""
    import matplotlib.pyplot as plt

    nodes = np.linspace(0, store.index["nodes"] - 1, count + 2).round().astype(int)[1:-1]
    figure, axes = plt.subplots(count, 1, figsize=(8, 1.2 * count + 0.6), dpi=110, squeeze=False)
    for axis, node in zip(axes[:, 0], nodes):
        axis.imshow(store.panorama(int(node)))
        axis.set_title(f"{house}, lattice node {node}", fontsize=8)
        axis.axis("off")
    figure.suptitle("sample panoramas (360 degrees, as rendered)")
    figure.tight_layout()
    return figure


def house_maps(evaluation: Evaluation, context: HouseContext, spec: ExperimentSpec, length: int) -> list[dict]:
    """One house's maps from its first sequence: their sizes, and their picture in `evaluation.figures`."""
    from ptm.viz.map_view import maps_figure

    rows = []
    steps = context.steps(0, length)
    built = method_maps(context, steps, spec.methods, [length])
    labels = {method.id: method.label for method in spec.methods}
    for method in spec.methods:
        topo = built[(method.id, length)]
        measures = context.measures(topo, steps)
        rows.append({"method": method.id, "length": length, "house": context.name, "vertices": len(topo),
                     "edges": topo.graph.number_of_edges(), "coverage_pct": measures["coverage_pct"]})
    evaluation.figures[f"{spec.name}-{context.name}.png"] = maps_figure(
        evaluation.data_dir, context.name, {labels[key[0]]: topo for key, topo in built.items()},
        f"{context.name}: maps from exploration sequence 0, {length} steps ({evaluation.label})")
    obs = Path(evaluation.data_dir) / "obs" / context.name
    if (obs / "index.json").is_file():
        evaluation.figures[f"panoramas-{context.name}.png"] = panoramas_figure(ObservationStore.open(obs),
                                                                              context.name)
    evaluation.advance()
    return rows


def maps(evaluation: Evaluation, spec: ExperimentSpec, lengths: list[int]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Each method's map from each house's first exploration sequence at the longest length, drawn per house."""
    length = max(lengths)
    evaluation.expect(spec.name, 1, "house")
    frame = pd.DataFrame(evaluation.per_house(house_maps, spec, length))
    table = frame.groupby(["method", "length"], sort=False).agg(
        vertices=("vertices", "mean"), edges=("edges", "mean"), coverage_pct=("coverage_pct", "mean"),
        houses=("house", "size")).reset_index()
    units = units_frame([{"method": row.method, "setting": row.length, "house": row.house, "unit": "0",
                          "value": float(row.vertices)} for row in frame.itertuples()])
    return table, units
