"""Map pictures (Figure 4): the maps each method builds from one exploration sequence, over the floor plan,
and sample panoramas of the house (what the agent sees)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ptm.config import Params
from ptm.data.obs_store import ObservationStore
from ptm.experiments.common import Evaluation, HouseOutput, ptm_snapshots, sptm_map
from ptm.experiments.context import HouseContext
from ptm.experiments.methods import method_maps
from ptm.experiments.result import Outcome, units_frame
from ptm.experiments.spec import ExperimentSpec
from ptm.memory.map_io import save_map
from ptm.viz.map_view import maps_figure
from ptm.viz.show import save_figure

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


def house_maps(evaluation: Evaluation, context: HouseContext, spec: ExperimentSpec, length: int) -> HouseOutput:
    """One house's maps from its first sequence: their sizes, their picture and the house's panoramas."""
    rows = []
    steps = context.steps(0, length)
    built = method_maps(context, steps, spec.methods, [length])
    labels = {method.id: method.label for method in spec.methods}
    for method in spec.methods:
        topo = built[(method.id, length)]
        measures = context.measures(topo, steps)
        rows.append(
            {
                "method": method.id,
                "length": length,
                "house": context.name,
                "vertices": len(topo),
                "edges": topo.graph.number_of_edges(),
                "coverage_pct": measures["coverage_pct"],
            }
        )
    figures = {}
    figures[f"{spec.name}-{context.name}.png"] = maps_figure(
        evaluation.data_dir,
        context.name,
        {labels[key[0]]: topo for key, topo in built.items()},
        f"{context.name}: maps from exploration sequence 0, {length} steps ({evaluation.label})",
    )
    obs = Path(evaluation.data_dir) / "obs" / context.name
    if (obs / "index.json").is_file():
        figures[f"panoramas-{context.name}.png"] = panoramas_figure(ObservationStore.open(obs), context.name)
    evaluation.advance()
    return HouseOutput(rows, figures)


def maps(evaluation: Evaluation, spec: ExperimentSpec, lengths: list[int]) -> Outcome:
    """Each method's map from each house's first exploration sequence at the longest length, drawn per house."""
    length = max(lengths)
    evaluation.expect(spec.name, 1, "house")
    output = evaluation.per_house(house_maps, spec, length)
    frame = pd.DataFrame(output.rows)
    table = (
        frame.groupby(["method", "length"], sort=False)
        .agg(
            vertices=("vertices", "mean"),
            edges=("edges", "mean"),
            coverage_pct=("coverage_pct", "mean"),
            houses=("house", "size"),
        )
        .reset_index()
    )
    units = units_frame(
        [
            {"method": row.method, "setting": row.length, "house": row.house, "unit": "0", "value": float(row.vertices)}
            for row in frame.itertuples()
        ]
    )
    return Outcome(table, units, output.figures)


def show_map(
    params: Params, data_dir: Path, house: str, out: Path, sequence: int = 0, length: int | None = None
) -> Path:
    """`ptm show map`: build both maps from one exploration (the components params select), save them beside
    the PNG, draw them.

    The saved maps hold each vertex's panorama (PTM) or narrow view (SPTM) when the house is rendered.
    """
    length = length or max(params.explore.lengths)
    rendered = (Path(data_dir) / "obs" / house / "index.json").is_file()
    context = HouseContext.open(params, data_dir, house, with_pixels=rendered)
    components = context.components.label
    try:
        steps = context.steps(sequence, length)
        theta = context.thresholds
        ptm = ptm_snapshots(context, steps, theta.shortcut, theta.sparsify, [len(steps)])
        maps = {"PTM": ptm[len(steps)], "SPTM": sptm_map(context, steps, 1.0)}
    finally:
        context.close()
    out = Path(out)
    for name, topo in maps.items():
        save_map(topo, out.with_name(f"{out.stem}-{name.lower()}"))
    labels = {"PTM": f"PTM (theta_shortcut {theta.shortcut:.4g}, theta_sparsify {theta.sparsify:.4g})", "SPTM": "SPTM"}
    figure = maps_figure(
        data_dir,
        house,
        {labels[name]: topo for name, topo in maps.items()},
        f"{house}: maps from exploration sequence {sequence}, {len(steps)} steps ({components})",
    )
    return save_figure(figure, out)
