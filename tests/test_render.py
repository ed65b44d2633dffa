import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from ptm.data.lattice import build_lattice
from ptm.data.obs_store import INDEX, PROGRESS, ObservationStore
from ptm.data.render import render_houses
from ptm.io import ArtifactError, read_json, write_json_atomic
from ptm.sim.camera import PanoramaCamera, roll
from ptm.sim.house import load_house
from ptm.sim.scene import Scene
from tests.conftest import REPO, micro_cli


def test_store_holds_one_panorama_per_lattice_node(micro, micro_world):
    for house in micro_world["houses"]:
        _, grid = load_house(micro_world["envs"], house)
        store = ObservationStore.open(micro_world["obs"] / house)
        lattice = build_lattice(grid, micro.render.lattice_spacing_m)
        assert store.index["nodes"] == len(lattice) == len(store.lattice)
        assert len(store.index["chunks"]) == -(-len(lattice) // micro.render.chunk_size)
        assert store.index["renderer"] == micro.camera.renderer
        assert store.verify() == []
        assert len(list((micro_world["obs"] / house).glob("chunk-*.npz"))) == len(store.index["chunks"])


def test_stored_panorama_equals_a_fresh_render_and_serves_any_heading(micro, micro_world):
    house = micro_world["houses"][0]
    spec, _ = load_house(micro_world["envs"], house)
    store = ObservationStore.open(micro_world["obs"] / house)
    node = len(store.lattice) // 2
    x, y = store.lattice.positions[node]
    with Scene(spec, micro_world["envs"], micro.world.agent_radius_m, micro.world.agent_height_m) as scene:
        fresh = PanoramaCamera(micro.camera).panorama(scene, float(x), float(y), 0.0)
    assert np.array_equal(store.panorama(node), fresh)
    assert np.array_equal(store.observe(float(x) + 0.01, float(y), 1.0), roll(fresh, 1.0))
    with pytest.raises(IndexError):
        store.panorama(len(store.lattice))


def test_render_is_byte_stable(micro, micro_world, tmp_path):
    house = micro_world["houses"][0]
    render_houses(micro, micro_world["envs"], tmp_path, [house], workers=2, progress=False)
    for path in (micro_world["obs"] / house).iterdir():
        assert (tmp_path / house / path.name).read_bytes() == path.read_bytes(), path.name


def test_damaged_chunk_is_detected_and_rendered_again(micro, micro_world, tmp_path):
    house = micro_world["houses"][0]
    shutil.copytree(micro_world["obs"] / house, tmp_path / house)
    chunk = tmp_path / house / "chunk-0001.npz"
    original = chunk.read_bytes()
    chunk.write_bytes(original[: len(original) // 2])
    store = ObservationStore.open(tmp_path / house)
    assert store.verify() == ["chunk-0001.npz"]
    with pytest.raises(ArtifactError, match="chunk-0001.npz: damaged"):
        store.panorama(micro.render.chunk_size)
    untouched = (tmp_path / house / "chunk-0000.npz").stat().st_mtime_ns
    summary = render_houses(micro, micro_world["envs"], tmp_path, [house], workers=1, progress=False)
    assert summary["chunks_rendered"] == 1
    assert chunk.read_bytes() == original
    assert (tmp_path / house / "chunk-0000.npz").stat().st_mtime_ns == untouched


def test_changed_camera_params_rerender_everything(micro, micro_world, tmp_path):
    house = micro_world["houses"][0]
    shutil.copytree(micro_world["obs"] / house, tmp_path / house)
    wider = micro.model_copy(update={"camera": micro.camera.model_copy(update={"pano_width": 88})})
    summary = render_houses(wider, micro_world["envs"], tmp_path, [house], workers=1, progress=False)
    assert summary["chunks_rendered"] == len(read_json(tmp_path / house / INDEX)["chunks"])
    assert ObservationStore.open(tmp_path / house).panorama(0).shape[1] == 88


@pytest.mark.slow  # worker processes, a server or a sweep: not in the fast loop
def test_killed_render_resumes_where_it_stopped(micro_world, tmp_path):
    house = micro_world["houses"][0]
    data = tmp_path / "data"
    shutil.copytree(micro_world["envs"], data / "envs")
    command = [
        sys.executable,
        "-m",
        "ptm.cli",
        "render",
        *micro_cli(data),
        "--houses",
        house,
        "--workers",
        "1",
        "--set",
        "render.chunk_size=4",
    ]
    process = subprocess.Popen(
        command,
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "PTM_NO_PROGRESS": "1"},
    )
    store_dir = data / "obs" / house
    deadline = time.time() + 120
    while time.time() < deadline and len(list(store_dir.glob("chunk-*.npz"))) < 3:
        time.sleep(0.02)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not (store_dir / INDEX).exists(), "the render finished before it could be killed"
    progress = read_json(store_dir / PROGRESS)
    done_before = {name: (store_dir / name).stat().st_mtime_ns for name in progress["chunks"]}
    assert len(done_before) >= 2
    total = -(-progress["nodes"] // 4)
    result = subprocess.run(
        command, cwd=tmp_path, capture_output=True, text=True, check=True, env={**os.environ, "PTM_NO_PROGRESS": "1"}
    )
    assert f'"chunks_rendered": {total - len(done_before)}' in result.stdout
    for name, stamp in done_before.items():
        assert (store_dir / name).stat().st_mtime_ns == stamp
    fresh = tmp_path / "fresh"
    from ptm.config import load_params

    params = load_params(REPO / "params.yaml", "micro", ["render.chunk_size=4"])
    render_houses(params, micro_world["envs"], fresh, [house], workers=1, progress=False)
    for path in fresh.joinpath(house).iterdir():
        assert (store_dir / path.name).read_bytes() == path.read_bytes(), path.name


def test_a_re_textured_house_is_rendered_again(micro, micro_world, tmp_path):
    house = micro_world["houses"][0]
    envs = tmp_path / "envs"
    shutil.copytree(micro_world["envs"], envs)
    shutil.copytree(micro_world["obs"] / house, tmp_path / "obs" / house)
    spec_path = envs / house / "house.json"
    spec = read_json(spec_path)
    bank = sorted(path.name for path in (envs / "textures").glob(f"{spec['split']}_*.png"))
    for room in spec["rooms"]:
        room["wall_texture"] = bank[(bank.index(room["wall_texture"]) + 1) % len(bank)]
    write_json_atomic(spec_path, spec)
    summary = render_houses(micro, envs, tmp_path / "obs", [house], workers=1, progress=False)
    assert summary["chunks_rendered"] == len(read_json(tmp_path / "obs" / house / INDEX)["chunks"])
    before, after = (ObservationStore.open(root / house) for root in (micro_world["obs"], tmp_path / "obs"))
    assert not np.array_equal(before.panorama(0), after.panorama(0))
