"""Topological maps drawn over the house seen from above, side by side (Figure 4's picture, `ptm show map`)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from ptm.memory.graph import TopoMap  # noqa: E402
from ptm.sim.house import load_house  # noqa: E402
from ptm.viz.show import floor_image  # noqa: E402

EDGE_COLOURS = {"temporal": "#555555", "shortcut": "#1f77b4", "merged": "#2ca02c"}


def _draw(axes: plt.Axes, topo: TopoMap, title: str) -> None:
    truth = topo.truth()
    for kind, colour in EDGE_COLOURS.items():
        segments = [
            [(truth[u].x, truth[u].y), (truth[v].x, truth[v].y)] for u, v, data in topo.edges() if data["kind"] == kind
        ]
        if segments:
            axes.add_collection(LineCollection(segments, colors=colour, linewidths=0.6, alpha=0.7, label=kind))
    xs = [truth[v].x for v in topo.vertices]
    ys = [truth[v].y for v in topo.vertices]
    axes.scatter(xs, ys, s=8 if len(xs) > 300 else 22, color="crimson", zorder=3, label="vertex")
    axes.set_title(f"{title}: {len(topo)} vertices, {topo.graph.number_of_edges()} edges", fontsize=9)
    axes.legend(loc="upper right", fontsize=7)


def maps_figure(data_dir: Path, house: str, maps: dict[str, TopoMap], title: str) -> plt.Figure:
    """The maps side by side over the house's floor plan (Figure 4's picture)."""
    spec, grid = load_house(Path(data_dir) / "envs", house)
    image = floor_image(spec, grid, Path(data_dir) / "envs")
    rows, cols = grid.shape
    x0, y0 = grid.origin
    extent = (x0, x0 + cols * grid.resolution, y0, y0 + rows * grid.resolution)
    figure, axes = plt.subplots(
        1, len(maps), figsize=(6.5 * len(maps), 6.5 * rows / cols + 1.0), dpi=110, squeeze=False
    )
    for axis, (label, topo) in zip(axes[0], maps.items()):
        axis.imshow(image, origin="lower", extent=extent, interpolation="nearest")
        _draw(axis, topo, label)
        axis.set_xlabel("x (m)")
    figure.suptitle(title)
    figure.tight_layout()
    return figure
