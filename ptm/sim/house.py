"""Houses from seeds: a floor plan, textured rooms and furniture, checked connected, saved as JSON + npz.

Furniture goes in one piece at a time; a piece that would block a door, overlap another or split the
free space (at the agent's radius) is taken out again, so every house is one connected region by
construction, and the final grid is ray-cast once more to confirm it.
"""

from __future__ import annotations

import logging
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ptm.config import HOUSE_NAME, WorldParams
from ptm.errors import InputError, MissingFile
from ptm.io import ArtifactError, read_json, same_bytes, sha256_file, write_bytes_atomic, write_json_atomic
from ptm.sim.layout import FloorPlan, Rect, door_keepouts, generate_plan, wall_boxes
from ptm.sim.occupancy import OccupancyGrid, grid_frame, navigable_of, occupancy_from_scene, raycast_free
from ptm.sim.scene import Scene, write_room_meshes

LOG = logging.getLogger(__name__)

SPLIT_KEYS = {"train": 0, "test": 1, "val": 2}  # generated splits: own layouts, own textures
GENERATED_SPLITS = tuple(SPLIT_KEYS)
PLACEMENT_TRIES = 12


@dataclass(frozen=True)
class Asset:
    """A pybullet_data model and the range of scales that give it a household size."""

    path: str
    loader: str
    scale: tuple[float, float]


FURNITURE = (
    Asset("table/table.urdf", "urdf", (0.7, 1.1)),
    Asset("table_square/table_square.urdf", "urdf", (1.0, 1.5)),
    Asset("kiva_shelf/model.sdf", "sdf", (0.5, 0.8)),
    Asset("teddy_large.urdf", "urdf", (0.15, 0.25)),
)
CLUTTER = (
    Asset("duck_vhacd.urdf", "urdf", (3.0, 5.0)),
    Asset("objects/mug.urdf", "urdf", (3.0, 4.5)),
    *(Asset(f"random_urdfs/{index:03d}/{index:03d}.urdf", "urdf", (2.5, 4.5)) for index in range(0, 1000, 7)),
)


def house_name(split: str, index: int) -> str:
    """The directory name of a generated house."""
    return f"{split}_{index:03d}"


def _room_specs(plan: FloorPlan, params: WorldParams, textures: list[str], rng: np.random.Generator) -> list[dict]:
    needed = 3 * len(plan.rooms)
    picks = rng.choice(len(textures), size=needed, replace=needed > len(textures))
    rooms = []
    for index, rect in enumerate(plan.rooms):
        walls = wall_boxes(plan, index, params.wall_thickness_m)
        rooms.append(
            {
                "rect": [rect.x0, rect.y0, rect.x1, rect.y1],
                "kind": plan.kinds[index],
                "walls": [[box.x0, box.y0, box.x1, box.y1] for box in walls],
                "wall_texture": textures[picks[3 * index]],
                "floor_texture": textures[picks[3 * index + 1]],
                "ceiling_texture": textures[picks[3 * index + 2]],
            }
        )
    return rooms


def _overlaps(a: tuple[float, float, float, float], b: Rect) -> bool:
    return a[0] < b.x1 and b.x0 < a[2] and a[1] < b.y1 and b.y0 < a[3]


class _Furnisher:
    """Places furniture into a loaded scene while keeping the free space one connected region."""

    def __init__(self, scene: Scene, plan: FloorPlan, params: WorldParams, ray_top: float) -> None:
        self.scene, self.plan, self.params, self.ray_top = scene, plan, params, ray_top
        footprint = plan.footprint
        self.origin, rows, cols = grid_frame(
            (footprint.x0, footprint.y0, footprint.x1, footprint.y1), params.grid_resolution_m
        )
        self.free = raycast_free(scene, self.origin, params.grid_resolution_m, slice(0, rows), slice(0, cols), ray_top)
        self.keepouts = door_keepouts(plan, depth=params.agent_radius_m * 2 + 0.4)
        self.placed: list[Rect] = []

    def _window(self, low: np.ndarray, high: np.ndarray) -> tuple[slice, slice]:
        res = self.params.grid_resolution_m
        rows, cols = self.free.shape
        c0 = max(0, int((low[0] - self.origin[0]) / res) - 2)
        c1 = min(cols, int((high[0] - self.origin[0]) / res) + 3)
        r0 = max(0, int((low[1] - self.origin[1]) / res) - 2)
        r1 = min(rows, int((high[1] - self.origin[1]) / res) + 3)
        return slice(r0, r1), slice(c0, c1)

    def try_place(self, asset: Asset, room: Rect, rng: np.random.Generator) -> dict[str, Any] | None:
        """Put `asset` somewhere in `room`, or leave the scene unchanged and return None."""
        scale = float(rng.uniform(*asset.scale))
        yaw = float(rng.uniform(-np.pi, np.pi))
        margin = self.params.wall_thickness_m / 2 + 0.05
        for _ in range(PLACEMENT_TRIES):
            x = float(rng.uniform(room.x0 + margin, room.x1 - margin))
            y = float(rng.uniform(room.y0 + margin, room.y1 - margin))
            item: dict[str, Any] = {
                "asset": asset.path,
                "loader": asset.loader,
                "scale": scale,
                "position": [x, y, 0.0],
                "yaw": yaw,
            }
            bodies = self.scene.add_furniture(item)
            lows, highs = zip(*(self.scene.body_aabb(body) for body in bodies))
            low, high = np.min(lows, axis=0), np.max(highs, axis=0)
            box = (low[0], low[1], high[0], high[1])
            inside = (
                room.x0 + margin <= low[0]
                and high[0] <= room.x1 - margin
                and room.y0 + margin <= low[1]
                and high[1] <= room.y1 - margin
            )
            clash = any(_overlaps(box, other) for other in self.keepouts + self.placed)
            if not inside or clash or high[2] - low[2] < 0.02:
                self.scene.remove_bodies(bodies)
                continue
            item["position"] = [x, y, float(-low[2])]
            self.scene.place(bodies, item["position"], yaw)
            window = self._window(low, high)
            before = self.free[window].copy()
            self.free[window] = raycast_free(
                self.scene, self.origin, self.params.grid_resolution_m, *window, self.ray_top
            )
            _, _, regions = navigable_of(self.free, self.params.grid_resolution_m, self.params.agent_radius_m)
            if regions == 1:
                self.placed.append(Rect(*box))
                return item
            self.free[window] = before
            self.scene.remove_bodies(bodies)
        return None


def generate_house(
    params: WorldParams, seed: int, split: str, index: int, textures: list[str], envs_dir: Path
) -> tuple[dict[str, Any], OccupancyGrid]:
    """Build one house from (seed, split, index); returns its JSON spec and its occupancy grid."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(11, SPLIT_KEYS[split], index)))
    plan = generate_plan(params, rng)
    footprint = plan.footprint
    spec: dict[str, Any] = {
        "name": house_name(split, index),
        "split": split,
        "kind": "procedural",
        "seed": seed,
        "index": index,
        "footprint": [footprint.x0, footprint.y0, footprint.x1, footprint.y1],
        "wall_height_m": params.wall_height_m,
        "ray_top_m": params.wall_height_m + 0.1,
        "floor_z_m": 0.0,
        "rooms": _room_specs(plan, params, textures, rng),
        "doors": [
            {
                "rooms": [door.a, door.b],
                "axis": door.axis,
                "position": door.position,
                "centre": door.centre,
                "width": door.width,
            }
            for door in plan.doors
        ],
        "furniture": [],
    }
    write_room_meshes(spec, envs_dir / spec["name"])
    with Scene(spec, envs_dir, params.agent_radius_m, params.agent_height_m) as scene:
        furnisher = _Furnisher(scene, plan, params, spec["ray_top_m"])
        for room_index, room in enumerate(plan.rooms):
            if plan.kinds[room_index] == "corridor":
                continue
            count = int(rng.integers(params.furniture_per_room[0], params.furniture_per_room[1] + 1))
            clutter = int(rng.integers(params.clutter_per_room[0], params.clutter_per_room[1] + 1))
            choices = [FURNITURE[int(rng.integers(len(FURNITURE)))] for _ in range(count)]
            choices += [CLUTTER[int(rng.integers(len(CLUTTER)))] for _ in range(clutter)]
            for asset in choices:
                item = furnisher.try_place(asset, room, rng)
                if item is not None:
                    spec["furniture"].append(item)
        grid, regions = occupancy_from_scene(
            scene, tuple(spec["footprint"]), params.grid_resolution_m, params.agent_radius_m, spec["ray_top_m"]
        )
    if regions != 1:
        raise RuntimeError(f"house {spec['name']}: free space has {regions} regions after furnishing")
    spec["occupancy"] = occupancy_summary(grid, regions)
    return spec, grid


def occupancy_summary(grid: OccupancyGrid, regions: int) -> dict[str, float]:
    """Areas of a grid, written into the house spec."""
    cell = grid.resolution**2
    return {
        "free_m2": float(grid.free.sum() * cell),
        "navigable_m2": float(grid.navigable.sum() * cell),
        "regions_at_agent_radius": regions,
        "resolution_m": grid.resolution,
    }


UP_AXES = ("z", "y")


def z_up_obj(text: str, up_axis: str) -> str:
    """An OBJ's text with z up: y-up vertices and normals (x, y, z) turn to (x, -z, y); all else is kept."""
    if up_axis == "z":
        return text
    lines = []
    for line in text.splitlines():
        parts = line.split()
        if len(parts) >= 4 and parts[0] in ("v", "vn"):
            x, y, z = parts[1:4]
            negated = z[1:] if z.startswith("-") else "-" + z.lstrip("+")
            line = " ".join([parts[0], x, negated, y, *parts[4:]])
        lines.append(line)
    return "\n".join(lines) + "\n"


def import_mesh(
    mesh_file: Path,
    name: str,
    split: str,
    params: WorldParams,
    envs_dir: Path,
    floor_z: float | None = None,
    up_axis: str = "z",
) -> tuple[dict[str, Any], OccupancyGrid]:
    """Turn a user's triangle mesh (.obj in metres, z or y up) into the house `name`, written under `envs_dir`
    with its ray-cast occupancy.

    The house is built in a temporary folder; only once it is complete, and only when its files differ from
    those of a house of that name, is it copied beside that house and put in its place, so a failed import
    leaves an existing house as it was and an unchanged one is not rewritten. Free space that falls into several
    regions where the agent fits is reduced to the largest (navigable), with a warning naming the file.
    """
    mesh_file, envs_dir = Path(mesh_file), Path(envs_dir)
    if up_axis not in UP_AXES:
        raise InputError(f"{mesh_file}: up axis {up_axis!r}, expected one of {UP_AXES}")
    if not mesh_file.is_file():
        raise MissingFile(f"{mesh_file}: no such mesh file")
    if mesh_file.suffix.lower() != ".obj":
        raise InputError(f"{mesh_file}: expected a Wavefront .obj triangle mesh")
    with tempfile.TemporaryDirectory(prefix="ptm-import-") as scratch:
        built = Path(scratch) / name
        built.mkdir()
        spec, grid = _ray_cast_mesh(mesh_file, built, split, params, floor_z, up_axis)
        write_house(built, spec, grid)
        if not _same_files(built, envs_dir / name):  # an unchanged house is left as it is
            staging = envs_dir / f".importing-{name}"
            shutil.rmtree(staging, ignore_errors=True)
            try:
                shutil.copytree(built, staging)
                _replace_folder(staging, envs_dir / name)
            finally:
                shutil.rmtree(staging, ignore_errors=True)
    if spec["occupancy"]["regions_at_agent_radius"] > 1:
        LOG.warning(
            "%s: free space falls into %d separate regions where the agent fits; house %s keeps the "
            "largest (%.1f of %.1f m2 free)",
            mesh_file,
            spec["occupancy"]["regions_at_agent_radius"],
            name,
            spec["occupancy"]["navigable_m2"],
            spec["occupancy"]["free_m2"],
        )
    return spec, grid


def _ray_cast_mesh(
    mesh_file: Path, house_dir: Path, split: str, params: WorldParams, floor_z: float | None, up_axis: str
) -> tuple[dict[str, Any], OccupancyGrid]:
    """The spec (the house named after `house_dir`) and grid of a mesh copied, z up, into `house_dir` with its
    materials."""
    import trimesh

    write_bytes_atomic(house_dir / "mesh.obj", z_up_obj(mesh_file.read_text(errors="replace"), up_axis).encode())
    try:
        mesh = trimesh.load(house_dir / "mesh.obj", force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise InputError(f"{mesh_file}: unreadable mesh ({exc})") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError(f"{mesh_file}: the mesh has no triangle faces")
    if not np.isfinite(mesh.vertices).all():
        raise InputError(f"{mesh_file}: the mesh has non-finite vertex coordinates")
    (x0, y0, z0), (x1, y1, _) = mesh.bounds
    floor = float(z0 if floor_z is None else floor_z)
    _copy_materials(mesh_file, house_dir)
    spec: dict[str, Any] = {
        "name": house_dir.name,
        "split": split,
        "kind": "mesh",
        "mesh": {"file": "mesh.obj", "source": mesh_file.name, "up_axis": up_axis},
        "footprint": [float(x0), float(y0), float(x1), float(y1)],
        "floor_z_m": floor,
        "ray_top_m": floor + params.agent_height_m,
        "furniture": [],
    }
    with Scene(spec, house_dir.parent, params.agent_radius_m, params.agent_height_m) as scene:
        band = tuple(params.agent_height_m * fraction for fraction in (0.15, 0.5, 0.9))
        spec["band_heights_m"] = list(band)
        grid, regions = occupancy_from_scene(
            scene,
            tuple(spec["footprint"]),
            params.grid_resolution_m,
            params.agent_radius_m,
            spec["ray_top_m"],
            floor,
            band,
        )
    if regions == 0:
        hint = " (is it y-up? try --up y)" if up_axis == "z" else ""
        raise InputError(f"{mesh_file}: no floor where the agent (radius {params.agent_radius_m} m) fits{hint}")
    spec["occupancy"] = occupancy_summary(grid, regions)
    return spec, grid


def _same_files(folder: Path, other: Path) -> bool:
    """Whether two folders hold the same files with the same bytes."""

    def files(root: Path) -> dict[str, Path]:
        return {str(path.relative_to(root)): path for path in root.rglob("*") if path.is_file()}

    mine, theirs = files(folder), files(other) if other.is_dir() else {}
    return mine.keys() == theirs.keys() and all(
        same_bytes(theirs[name], path.read_bytes()) for name, path in mine.items()
    )


def _replace_folder(complete: Path, target: Path) -> None:
    """Put the folder `complete` at `target`, removing what was there only after the new one is in place."""
    if not target.exists():
        complete.rename(target)
        return
    retired = target.with_name(f".replaced-{target.name}")
    shutil.rmtree(retired, ignore_errors=True)
    target.rename(retired)
    complete.rename(target)
    shutil.rmtree(retired)


def _referenced(path: Path, keyword: str) -> list[str]:
    """File names a mesh or material file names after `keyword` (mtllib, map_Kd)."""
    names = []
    for line in path.read_text(errors="replace").splitlines():
        parts = line.strip().split(maxsplit=1)
        if len(parts) == 2 and parts[0] == keyword:
            names.append(parts[1].strip())
    return names


def _copy_materials(mesh_file: Path, house_dir: Path) -> None:
    """Copy the .mtl files a mesh names and the textures they name, so the house renders as the user's."""
    for library in _referenced(mesh_file, "mtllib"):
        source = mesh_file.parent / library
        if not source.is_file():
            raise MissingFile(f"{mesh_file}: names material library {library}, which is missing")
        shutil.copyfile(source, house_dir / library)
        for texture in _referenced(source, "map_Kd"):
            if (source.parent / texture).is_file():
                (house_dir / texture).parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(source.parent / texture, house_dir / texture)


def save_house(envs_dir: Path, spec: dict[str, Any], grid: OccupancyGrid) -> None:
    """Write the house `spec` names under `envs_dir` (`write_house`)."""
    write_house(Path(envs_dir) / spec["name"], spec, grid)


def write_house(house_dir: Path, spec: dict[str, Any], grid: OccupancyGrid) -> None:
    """Write occupancy.npz, then house.json (last, so a house.json means a complete house) into `house_dir`."""
    spec = dict(spec, occupancy_sha256=grid.save(house_dir / "occupancy.npz"))
    write_json_atomic(house_dir / "house.json", spec)


def load_house(envs_dir: Path, name: str) -> tuple[dict[str, Any], OccupancyGrid]:
    """Read a house's spec and grid, checking the grid is the one the spec was written with."""
    house_dir = Path(envs_dir) / name
    spec = read_json(house_dir / "house.json", "house spec")
    grid_path = house_dir / "occupancy.npz"
    if not grid_path.is_file() or sha256_file(grid_path) != spec.get("occupancy_sha256"):
        raise ArtifactError(f"{grid_path}: missing or does not match {house_dir / 'house.json'}")
    return spec, OccupancyGrid.load(grid_path)


def index_splits(data_dir: Path) -> dict[str, list[str]]:
    """The envs index's houses by split, each name checked to stay inside the data folder."""
    index = Path(data_dir) / "envs" / "index.json"
    splits = read_json(index, "envs index (run `ptm envs`)")["splits"]
    for split, names in splits.items():
        unsafe = [name for name in names if not isinstance(name, str) or not HOUSE_NAME.fullmatch(name)]
        if unsafe:
            raise ArtifactError(f"{index}: splits.{split}: {unsafe[0]!r} is no house name (letters, digits, '_', '-')")
    return splits


def split_houses(data_dir: Path, split: str) -> list[str]:
    """The houses of a split, from the envs index."""
    splits = index_splits(data_dir)
    if split not in splits:
        raise ArtifactError(f"{Path(data_dir) / 'envs' / 'index.json'}: no split {split!r} (have {sorted(splits)})")
    return splits[split]


def all_houses(data_dir: Path) -> list[str]:
    """Every house of the envs index, split by split (generated houses and imported meshes)."""
    return [name for names in index_splits(data_dir).values() for name in names]
