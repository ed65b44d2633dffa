"""Pictures a person can check: a house from above with a trajectory, a panorama with its views."""

from __future__ import annotations

import math
from pathlib import Path
from typing import cast

import cv2
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ptm.config import Params  # noqa: E402
from ptm.io import write_png_atomic  # noqa: E402
from ptm.sim.camera import PanoramaCamera, ViewCutter  # noqa: E402
from ptm.sim.house import load_house  # noqa: E402
from ptm.sim.occupancy import OccupancyGrid  # noqa: E402
from ptm.sim.scene import FLOOR_TILE_M, Scene  # noqa: E402


def floor_image(spec: dict, grid: OccupancyGrid, envs_dir: Path) -> np.ndarray:
    """RGB top-down picture: each room's floor painted with its own texture, obstacles dark."""
    rows, cols = grid.shape
    image = np.full((rows, cols, 3), 255, dtype=np.uint8)
    tile_px = max(2, int(round(FLOOR_TILE_M / grid.resolution)))
    for room in spec.get("rooms", []):
        tile = cast(np.ndarray, cv2.imread(str(envs_dir / "textures" / room["floor_texture"])))[:, :, ::-1]
        tile = cv2.resize(tile, (tile_px, tile_px), interpolation=cv2.INTER_AREA)
        (r0, c0), (r1, c1) = [np.array(grid.cell_of(x, y)) for x, y in (room["rect"][:2], room["rect"][2:])]
        r0, c0, r1, c1 = max(r0, 0), max(c0, 0), min(r1, rows), min(c1, cols)
        reps = (math.ceil((r1 - r0) / tile_px) + 1, math.ceil((c1 - c0) / tile_px) + 1, 1)
        image[r0:r1, c0:c1] = np.tile(tile, reps)[: r1 - r0, : c1 - c0]
    image = (image * 0.55 + 255 * 0.45).astype(np.uint8)
    image[~grid.free] = (40, 40, 48)
    image[grid.free & ~grid.navigable] = (image[grid.free & ~grid.navigable] * 0.6).astype(np.uint8)
    return image


def show_env(params: Params, envs_dir: Path, house: str, out: Path, trajectory: pd.DataFrame | None) -> Path:
    """Write a PNG of `house` from above: rooms, furniture, navigable space and one trajectory."""
    spec, grid = load_house(envs_dir, house)
    image = floor_image(spec, grid, envs_dir)
    rows, cols = grid.shape
    x0, y0 = grid.origin
    extent = (x0, x0 + cols * grid.resolution, y0, y0 + rows * grid.resolution)
    figure, axes = plt.subplots(figsize=(9, 9 * rows / cols + 0.8), dpi=110)
    axes.imshow(image, origin="lower", extent=extent, interpolation="nearest")
    for number, room in enumerate(spec.get("rooms", [])):
        cx, cy = (room["rect"][0] + room["rect"][2]) / 2, (room["rect"][1] + room["rect"][3]) / 2
        axes.text(
            cx,
            cy,
            f"{room['kind']} {number}",
            ha="center",
            va="center",
            fontsize=8,
            bbox={"facecolor": "white", "alpha": 0.7, "linewidth": 0},
        )
    if trajectory is not None and len(trajectory):
        axes.plot(
            trajectory["x"],
            trajectory["y"],
            color="crimson",
            linewidth=1.0,
            alpha=0.85,
            label=f"exploration, {len(trajectory)} steps",
        )
        axes.scatter(trajectory["x"].iloc[:1], trajectory["y"].iloc[:1], color="crimson", marker="o", zorder=3)
        axes.legend(loc="upper right", fontsize=8)
    occupancy = spec["occupancy"]
    axes.set_title(
        f"{house} ({spec['split']}): {occupancy['navigable_m2']:.0f} m$^2$ navigable, "
        f"{len(spec.get('rooms', []))} rooms, {len(spec.get('furniture', []))} objects"
    )
    axes.set_xlabel("x (m)")
    axes.set_ylabel("y (m)")
    return save_figure(figure, out)


def show_pano(
    params: Params, envs_dir: Path, house: str, out: Path, x: float | None, y: float | None, theta: float
) -> Path:
    """Write a PNG of a freshly rendered panorama at (x, y, theta), its network views and SPTM's view."""
    spec, grid = load_house(envs_dir, house)
    if x is None or y is None:
        cells = np.argwhere(grid.navigable & (grid.clearance >= grid.clearance[grid.navigable].max() * 0.6))
        row, col = cells[len(cells) // 2]
        x, y = (float(value) for value in grid.centre_of(row, col))
    camera, cutter = PanoramaCamera(params.camera), ViewCutter(params.camera)
    with Scene(
        spec, envs_dir, params.world.agent_radius_m, params.world.agent_height_m, params.camera.renderer
    ) as scene:
        panorama = camera.panorama(scene, x, y, theta)
    views = cutter.views(panorama)
    count = len(views) + 1
    figure = plt.figure(figsize=(2.4 * count, 5.2), dpi=110)
    top = figure.add_subplot(2, 1, 1)
    top.imshow(panorama)
    top.set_title(
        f"{house}: panorama at x={x:.2f} m, y={y:.2f} m, heading {math.degrees(theta):.0f} deg "
        f"(centre column = heading)"
    )
    top.axis("off")
    spacing = 360 / len(views)
    for number, view in enumerate(views):
        axes = figure.add_subplot(2, count, count + number + 1)
        axes.imshow(view)
        axes.set_title(f"view {number}: {number * spacing:.0f} deg cw", fontsize=8)
        axes.axis("off")
    axes = figure.add_subplot(2, count, 2 * count)
    axes.imshow(cutter.narrow(panorama))
    axes.set_title(f"SPTM view ({params.camera.sptm_fov_deg:.0f} deg)", fontsize=8)
    axes.axis("off")
    return save_figure(figure, out)


def save_figure(figure: plt.Figure, out: Path) -> Path:
    """Lay a figure out and write it as a PNG atomically; its path."""
    out = Path(out)
    figure.tight_layout()
    write_png_atomic(figure, out)
    plt.close(figure)
    return out
