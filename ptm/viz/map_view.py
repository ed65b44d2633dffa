"""`ptm show map`: a PTM and SPTM's graph over the house seen from above, side by side (Figure 4)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from ptm.config import Params  # noqa: E402
from ptm.experiments.common import ptm_snapshots, sptm_map  # noqa: E402
from ptm.experiments.context import HouseContext  # noqa: E402
from ptm.memory.graph import TopoMap  # noqa: E402
from ptm.memory.map_io import save_map  # noqa: E402
from ptm.sim.house import load_house  # noqa: E402
from ptm.viz.show import _floor_image, _save  # noqa: E402

EDGE_COLOURS = {"temporal": "#555555", "shortcut": "#1f77b4", "merged": "#2ca02c"}


def _draw(axes: plt.Axes, topo: TopoMap, title: str) -> None:
    truth = topo.truth()
    for kind, colour in EDGE_COLOURS.items():
        segments = [[(truth[u].x, truth[u].y), (truth[v].x, truth[v].y)] for u, v, data in topo.edges()
                    if data["kind"] == kind]
        if segments:
            axes.add_collection(LineCollection(segments, colors=colour, linewidths=0.6, alpha=0.7, label=kind))
    xs = [truth[v].x for v in topo.vertices]
    ys = [truth[v].y for v in topo.vertices]
    axes.scatter(xs, ys, s=8 if len(xs) > 300 else 22, color="crimson", zorder=3, label="vertex")
    axes.set_title(f"{title}: {len(topo)} vertices, {topo.graph.number_of_edges()} edges", fontsize=9)
    axes.legend(loc="upper right", fontsize=7)


def show_map(params: Params, data_dir: Path, house: str, out: Path, sequence: int = 0,
             length: int | None = None) -> Path:
    """Build both maps from one exploration (the components params select), save them beside the PNG, draw them.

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
    figure = maps_figure(data_dir, house, {labels[name]: topo for name, topo in maps.items()},
                         f"{house}: maps from exploration sequence {sequence}, {len(steps)} steps ({components})")
    return _save(figure, out)


def maps_figure(data_dir: Path, house: str, maps: dict[str, TopoMap], title: str) -> plt.Figure:
    """The maps side by side over the house's floor plan (Figure 4's picture)."""
    spec, grid = load_house(Path(data_dir) / "envs", house)
    image = _floor_image(spec, grid, Path(data_dir) / "envs")
    rows, cols = grid.shape
    x0, y0 = grid.origin
    extent = (x0, x0 + cols * grid.resolution, y0, y0 + rows * grid.resolution)
    figure, axes = plt.subplots(1, len(maps), figsize=(6.5 * len(maps), 6.5 * rows / cols + 1.0), dpi=110,
                                squeeze=False)
    for axis, (label, topo) in zip(axes[0], maps.items()):
        axis.imshow(image, origin="lower", extent=extent, interpolation="nearest")
        _draw(axis, topo, label)
        axis.set_xlabel("x (m)")
    figure.suptitle(title)
    figure.tight_layout()
    return figure
