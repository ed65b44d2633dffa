"""`ptm bench render`: our panorama pipeline against bare getCameraImage calls, in one run."""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path
from typing import Any

import pybullet as p

from ptm.config import Params
from ptm.data.lattice import build_lattice
from ptm.data.obs_store import INDEX
from ptm.data.render import render_houses
from ptm.io import read_json
from ptm.sim.camera import PanoramaCamera
from ptm.sim.envs import write_textures
from ptm.sim.house import generate_house, house_name, load_house, save_house
from ptm.sim.occupancy import OccupancyGrid
from ptm.sim.scene import Scene


def bench_house(params: Params, envs_dir: Path) -> tuple[str, OccupancyGrid]:
    """One generated training house (and the textures it needs) under `envs_dir`: its name and grid."""
    textures = write_textures(params, envs_dir)
    spec, grid = generate_house(params.world, params.seed, "train", 0, textures["train"], envs_dir)
    save_house(envs_dir, spec, grid)
    return house_name("train", 0), grid


def _raw_views_per_s(
    params: Params, envs_dir: Path, house: str, positions: list[tuple[float, float]], calls: int
) -> float:
    spec, _ = load_house(envs_dir, house)
    camera = PanoramaCamera(params.camera)
    width, height = camera.view_width, camera.view_height
    renderer = p.ER_BULLET_HARDWARE_OPENGL if params.camera.renderer == "egl" else p.ER_TINY_RENDERER
    with Scene(
        spec, envs_dir, params.world.agent_radius_m, params.world.agent_height_m, params.camera.renderer
    ) as scene:
        projection = p.computeProjectionMatrixFOV(
            camera.vertical_fov_deg,
            width / height,
            params.camera.near_m,
            params.camera.far_m,
            physicsClientId=scene.client,
        )
        views = []
        for number in range(calls):
            x, y = positions[number % len(positions)]
            yaw = (number % params.camera.render_views) * 2 * math.pi / params.camera.render_views
            eye = [x, y, params.camera.camera_height_m]
            target = [x + math.cos(yaw), y + math.sin(yaw), params.camera.camera_height_m]
            views.append(p.computeViewMatrix(eye, target, [0, 0, 1], physicsClientId=scene.client))
        started = time.perf_counter()
        for view in views:
            p.getCameraImage(
                width,
                height,
                view,
                projection,
                renderer=renderer,
                shadow=0,
                flags=p.ER_NO_SEGMENTATION_MASK,
                physicsClientId=scene.client,
            )
        return calls / (time.perf_counter() - started)


def bench_render(params: Params, panoramas: int = 240, workers: int = 2) -> dict[str, Any]:
    """Measure panoramas/s on one worker and on a pool, raw views/s, and the bytes a panorama takes.

    The pool is timed twice: `pool_speedup_cold` includes starting the fork server (a one-time cost of
    a whole render, about half a second here); `pool_speedup` reuses the started server, as every render
    after the first house does. Both include starting the workers and loading the house in each.
    """
    chunk = max(1, panoramas // (4 * workers))
    camera = PanoramaCamera(params.camera)
    params = params.model_copy(update={"render": params.render.model_copy(update={"chunk_size": chunk})})
    with tempfile.TemporaryDirectory(prefix="ptm-bench-render-") as work:
        envs_dir, obs_dir = Path(work) / "envs", Path(work) / "obs"
        house, grid = bench_house(params, envs_dir)
        positions = build_lattice(grid, params.render.lattice_spacing_m).positions
        count = min(panoramas, len(positions))
        views_per_panorama = params.camera.render_views
        raw = _raw_views_per_s(
            params,
            envs_dir,
            house,
            [(float(x), float(y)) for x, y in positions[:count]],
            min(count * views_per_panorama, 400),
        )
        single = render_houses(params, envs_dir, obs_dir / "one", [house], workers=1, node_limit=count, progress=False)
        cold = render_houses(
            params, envs_dir, obs_dir / "cold", [house], workers=workers, node_limit=count, progress=False
        )
        pooled = render_houses(
            params, envs_dir, obs_dir / "pool", [house], workers=workers, node_limit=count, progress=False
        )
        index = read_json(obs_dir / "one" / house / INDEX)
        stored = sum((obs_dir / "one" / house / entry["file"]).stat().st_size for entry in index["chunks"])
    return {
        "profile": params.profile,
        "renderer": params.camera.renderer,
        "pano_shape": [params.camera.pano_height, params.camera.pano_width, 3],
        "view_shape": [camera.view_height, camera.view_width],
        "panoramas": count,
        "views_per_panorama": views_per_panorama,
        "raw_views_per_s": raw,
        "panoramas_per_s": pooled["panoramas_per_s"],
        "panoramas_per_s_one_worker": single["panoramas_per_s"],
        "overhead_ratio": single["panoramas_per_s"] / (raw / views_per_panorama),
        "pool_workers": workers,
        "pool_speedup": pooled["panoramas_per_s"] / single["panoramas_per_s"],
        "pool_speedup_cold": cold["panoramas_per_s"] / single["panoramas_per_s"],
        "bytes_per_panorama": stored / count,
        "targets": {"overhead_ratio": ">= 0.85", "pool_speedup": ">= 1.7 (2 workers, 2 cores)"},
    }
