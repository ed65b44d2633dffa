"""`ptm envs`: the train and test houses of a profile, with their texture banks, resumable house by house,
and the meshes params name (`world.meshes`), imported into their split."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import cv2
from tqdm import tqdm

from ptm.config import Params
from ptm.io import ArtifactError, read_json, write_bytes_atomic, write_json_atomic
from ptm.progress import quiet
from ptm.sim.house import GENERATED_SPLITS, generate_house, house_name, import_mesh, load_house, save_house
from ptm.sim.textures import texture_bank

INDEX = "index.json"


def write_textures(params: Params, envs_dir: Path) -> dict[str, list[str]]:
    """Write every generated split's texture bank as PNG tiles; returns the file names per split."""
    names: dict[str, list[str]] = {}
    for split in GENERATED_SPLITS:
        names[split] = []
        for number, tile in enumerate(texture_bank(params.seed, split, params.world.textures_per_split)):
            name = f"{split}_{number:03d}.png"
            ok, encoded = cv2.imencode(".png", cv2.cvtColor(tile, cv2.COLOR_RGB2BGR))
            if not ok:
                raise RuntimeError(f"could not encode texture {name}")
            path = envs_dir / "textures" / name
            if not path.is_file() or path.read_bytes() != encoded.tobytes():
                write_bytes_atomic(path, encoded.tobytes())
            names[split].append(name)
    return names


def house_names(params: Params) -> dict[str, list[str]]:
    """The names of a profile's houses per split."""
    counts = {
        "train": params.world.train_houses,
        "test": params.world.test_houses,
        "val": params.world.validation_houses,
    }
    return {split: [house_name(split, index) for index in range(counts[split])] for split in GENERATED_SPLITS}


def _is_current(envs_dir: Path, name: str, key: str) -> bool:
    try:
        spec, _ = load_house(envs_dir, name)
    except ArtifactError:
        return False
    return spec.get("params_key") == key


def generated_key(params: Params) -> str:
    """What a generated house depends on: the seed and the world section, imported meshes aside."""
    world = params.world.model_dump(mode="json", exclude={"meshes"})
    return hashlib.sha256(json.dumps({"seed": params.seed, "world": world}, sort_keys=True).encode()).hexdigest()[:16]


def generate_envs(
    params: Params, envs_dir: Path, progress: bool = True, base_dir: Path | None = None
) -> dict[str, Any]:
    """Generate every house of the profile that is not already there with the same parameters, then import
    the meshes of `world.meshes` (their paths relative to `base_dir`, default the working directory)."""
    envs_dir = Path(envs_dir)
    textures = write_textures(params, envs_dir)
    key = generated_key(params)
    names = house_names(params)
    todo = [(split, index) for split in GENERATED_SPLITS for index in range(len(names[split]))]
    disable = not progress or quiet()
    summary = []
    for split, index in tqdm(todo, desc="envs", unit="house", disable=disable):
        name = house_name(split, index)
        if not _is_current(envs_dir, name, key):
            spec, grid = generate_house(params.world, params.seed, split, index, textures[split], envs_dir)
            spec["params_key"] = key
            save_house(envs_dir, spec, grid)
        spec, _ = load_house(envs_dir, name)
        summary.append(
            {
                "name": name,
                "split": split,
                "rooms": len(spec["rooms"]),
                "furniture": len(spec["furniture"]),
                **spec["occupancy"],
            }
        )
    index = {"houses": summary, "splits": names, "params_key": key}
    for mesh in params.world.meshes:
        spec, _ = import_mesh(
            Path(base_dir or Path.cwd()) / mesh.file,
            mesh.name,
            mesh.split,
            params.world,
            envs_dir,
            mesh.floor_z,
            mesh.up,
        )
        index = registered(index, spec)
    write_json_atomic(envs_dir / INDEX, index)
    return index


def add_mesh_house(
    params: Params, envs_dir: Path, mesh_file: Path, name: str, split: str, floor_z: float | None, up_axis: str = "z"
) -> dict[str, Any]:
    """Import a user's .obj as a house and register it in a split of the envs index (a fresh index when
    the data directory has none), so render, explore and the experiments take it like a generated house."""
    envs_dir = Path(envs_dir)
    spec, _ = import_mesh(mesh_file, name, split, params.world, envs_dir, floor_z, up_axis)
    index_path = envs_dir / INDEX
    write_json_atomic(
        index_path, registered(read_json(index_path) if index_path.is_file() else {"houses": [], "splits": {}}, spec)
    )
    return spec


def registered(index: dict[str, Any], spec: dict[str, Any]) -> dict[str, Any]:
    """The envs index with the imported house `spec` in its split (and in no other), listed among the meshes."""
    name, split = spec["name"], spec["split"]
    splits = {other: [house for house in names if house != name] for other, names in index["splits"].items()}
    for other in ("train", "test", split):
        splits.setdefault(other, [])
    splits[split].append(name)
    houses = [house for house in index["houses"] if house["name"] != name] + [
        {"name": name, "split": split, "rooms": 0, "furniture": 0, **spec["occupancy"]}
    ]
    return {**index, "splits": splits, "houses": houses, "meshes": sorted(set(index.get("meshes", [])) | {name})}
