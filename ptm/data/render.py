"""`ptm render`: fill each house's observation store, chunk by chunk, over `ptm.parallel.fan_out`'s workers.

Each worker holds one pybullet DIRECT client with the house loaded and writes its chunk files itself
(atomically); the parent records finished chunks in progress.json, so a killed render resumes where it
stopped, and a chunk whose bytes no longer match is rendered again.
"""

from __future__ import annotations

import functools
import hashlib
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from tqdm import tqdm

from ptm.config import Params
from ptm.data.lattice import build_lattice
from ptm.data.obs_store import INDEX, LATTICE, PROGRESS, chunk_name, chunk_ranges, valid_chunks
from ptm.io import read_json, read_npz, sha256_file, write_json_atomic, write_npz_atomic
from ptm.parallel import fan_out
from ptm.progress import quiet
from ptm.sim.camera import PanoramaCamera
from ptm.sim.house import load_house
from ptm.sim.scene import SURFACE_TEXTURES, Scene


@dataclass(frozen=True)
class ChunkTask:
    """One chunk of one house to render."""

    envs_dir: str
    obs_dir: str
    house: str
    number: int
    start: int
    stop: int


_WORKER: dict[str, Any] = {}


def _worker_setup(params: Params) -> None:
    cv2.setNumThreads(1)
    if "scene" in _WORKER:  # a Ray worker outlives its fan-out: the last one's house
        _WORKER["scene"].close()
    _WORKER.clear()
    _WORKER["params"] = params


def _worker_scene(task: ChunkTask) -> tuple[Scene, PanoramaCamera, np.ndarray]:
    if _WORKER.get("house") != task.house:
        if "scene" in _WORKER:
            _WORKER["scene"].close()
        params: Params = _WORKER["params"]
        spec, _ = load_house(Path(task.envs_dir), task.house)
        _WORKER["scene"] = Scene(
            spec, Path(task.envs_dir), params.world.agent_radius_m, params.world.agent_height_m, params.camera.renderer
        )
        _WORKER["camera"] = PanoramaCamera(params.camera)
        _WORKER["positions"] = read_npz(Path(task.obs_dir) / task.house / LATTICE, ("positions",))["positions"]
        _WORKER["house"] = task.house
    return _WORKER["scene"], _WORKER["camera"], _WORKER["positions"]


def render_chunk(task: ChunkTask) -> tuple[ChunkTask, str]:
    """Render and write one chunk; returns the task and the chunk file's sha256."""
    scene, camera, positions = _worker_scene(task)
    panoramas = np.stack(
        [camera.panorama(scene, float(x), float(y), 0.0) for x, y in positions[task.start : task.stop]]
    )
    nodes = np.arange(task.start, task.stop, dtype=np.int64)
    path = Path(task.obs_dir) / task.house / chunk_name(task.number)
    digest = write_npz_atomic(path, {"panoramas": panoramas, "nodes": nodes}, _WORKER["params"].render.compress_level)
    return task, digest


def appearance_digest(envs_dir: Path, house: str, spec: dict[str, Any]) -> str:
    """sha256 of what a house looks like: every file of its folder (spec, occupancy, meshes, a mesh's own
    materials) and the bank textures its rooms name, so a re-textured house is rendered again."""
    house_dir = Path(envs_dir) / house
    textures = sorted({room[key] for room in spec.get("rooms", []) for key in SURFACE_TEXTURES.values() if key in room})
    files = [(path.relative_to(house_dir).as_posix(), path) for path in sorted(house_dir.rglob("*")) if path.is_file()]
    files += [(f"textures/{name}", Path(envs_dir) / "textures" / name) for name in textures]
    digest = hashlib.sha256()
    for name, path in files:
        digest.update(f"{name}\0{sha256_file(path)}\n".encode())
    return digest.hexdigest()


def store_key(params: Params, envs_dir: Path, house: str, spec: dict[str, Any]) -> str:
    """What a store depends on: the house's looks, the camera and the lattice; a change re-renders it."""
    digest = params.section_hash("camera") + params.section_hash("render")
    return f"{appearance_digest(envs_dir, house, spec)[:16]}-{digest}-{params.render.lattice_spacing_m}"


def _finished_chunks(house_dir: Path, key: str) -> dict[str, str]:
    """Chunks recorded by the index (finished store) or progress file (interrupted one) under the same
    key whose bytes still match."""
    name = INDEX if (house_dir / INDEX).is_file() else PROGRESS
    try:
        previous = read_json(house_dir / name)
    except ValueError:
        return {}
    if previous.get("key") != key:
        return {}
    recorded = previous["chunks"]
    if isinstance(recorded, list):
        recorded = {entry["file"]: entry["sha256"] for entry in recorded}
    return valid_chunks(house_dir, recorded)


def _prepare_house(
    params: Params, envs_dir: Path, obs_dir: Path, house: str, node_limit: int | None
) -> tuple[list[ChunkTask], dict[str, Any]]:
    """Read what is already done, list the chunks left to render and write the lattice (a complete store is
    left as it is)."""
    spec, grid = load_house(envs_dir, house)
    house_dir = obs_dir / house
    key = store_key(params, envs_dir, house, spec) + (f"-first{node_limit}" if node_limit else "")
    lattice = build_lattice(grid, params.render.lattice_spacing_m)
    positions = lattice.positions[:node_limit] if node_limit else lattice.positions
    state: dict[str, Any] = {
        "key": key,
        "house": house,
        "nodes": len(positions),
        "chunk_size": params.render.chunk_size,
        "chunks": _finished_chunks(house_dir, key),
    }
    if not state["chunks"]:
        for stale in house_dir.glob("chunk-*.npz"):
            stale.unlink()
    tasks = [
        ChunkTask(str(envs_dir), str(obs_dir), house, number, start, stop)
        for number, (start, stop) in enumerate(chunk_ranges(len(positions), params.render.chunk_size))
        if chunk_name(number) not in state["chunks"]
    ]
    if tasks:  # a complete store under this key keeps its index, and its lattice holds these positions
        (house_dir / INDEX).unlink(missing_ok=True)
        write_json_atomic(house_dir / PROGRESS, state)
    write_npz_atomic(house_dir / LATTICE, {"positions": positions})
    return tasks, state


def _finish_house(params: Params, obs_dir: Path, state: dict[str, Any]) -> dict[str, Any]:
    ranges = chunk_ranges(state["nodes"], state["chunk_size"])
    index = {
        "key": state["key"],
        "house": state["house"],
        "nodes": state["nodes"],
        "chunk_size": state["chunk_size"],
        "lattice_spacing_m": params.render.lattice_spacing_m,
        "renderer": params.camera.renderer,
        "pano_shape": [params.camera.pano_height, params.camera.pano_width, 3],
        "heading_at_centre": 0.0,
        "chunks": [
            {"file": chunk_name(number), "start": start, "stop": stop, "sha256": state["chunks"][chunk_name(number)]}
            for number, (start, stop) in enumerate(ranges)
        ],
    }
    write_json_atomic(obs_dir / state["house"] / INDEX, index)
    (obs_dir / state["house"] / PROGRESS).unlink(missing_ok=True)
    return index


def _run(tasks: list[ChunkTask], params: Params, workers: int) -> Iterable[tuple[ChunkTask, str]]:
    if workers <= 1 or len(tasks) <= 1:
        _worker_setup(params)
        for task in tasks:
            yield render_chunk(task)
        return
    calls = [(task,) for task in tasks]
    for _, done in fan_out(
        render_chunk,
        calls,
        workers,
        ["ptm.data.render"],
        0,
        backend=params.parallel,
        setup=functools.partial(_worker_setup, params),
    ):
        yield done


def render_houses(
    params: Params,
    envs_dir: Path,
    obs_dir: Path,
    houses: list[str],
    workers: int | None = None,
    node_limit: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Render every house's store (resuming); returns counts and timing."""
    workers = workers or params.render.workers
    started = time.perf_counter()
    states, tasks = {}, []
    for house in houses:
        house_tasks, states[house] = _prepare_house(params, envs_dir, obs_dir, house, node_limit)
        tasks += house_tasks
    remaining = {house: sum(1 for task in tasks if task.house == house) for house in houses}
    for house in houses:
        if remaining[house] == 0:
            _finish_house(params, obs_dir, states[house])
    total = sum(task.stop - task.start for task in tasks)
    rendered = 0
    disable = not progress or quiet()
    with tqdm(total=total, desc="render", unit="pano", disable=disable) as bar:
        for task, digest in _run(tasks, params, workers):
            state = states[task.house]
            state["chunks"][chunk_name(task.number)] = digest
            write_json_atomic(obs_dir / task.house / PROGRESS, state)
            remaining[task.house] -= 1
            if remaining[task.house] == 0:
                _finish_house(params, obs_dir, state)
            rendered += task.stop - task.start
            bar.update(task.stop - task.start)
    seconds = time.perf_counter() - started
    return {
        "houses": len(houses),
        "panoramas_total": sum(state["nodes"] for state in states.values()),
        "panoramas_rendered": rendered,
        "chunks_rendered": len(tasks),
        "seconds": seconds,
        "panoramas_per_s": rendered / seconds if seconds > 0 else 0.0,
    }
