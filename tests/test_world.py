import json

import numpy as np
import pytest
import trimesh

from ptm.io import ArtifactError
from ptm.sim.camera import PanoramaCamera
from ptm.sim.envs import generate_envs
from ptm.sim.house import import_mesh, load_house
from ptm.sim.layout import generate_plan
from ptm.sim.occupancy import free_components, occupancy_from_scene
from ptm.sim.scene import Scene
from ptm.sim.textures import bank_digests, texture_bank
from tests.conftest import REPO


def test_every_house_is_one_connected_region_by_a_fresh_ray_cast(micro, micro_world):
    for house in micro_world["houses"]:
        spec, stored = load_house(micro_world["envs"], house)
        with Scene(spec, micro_world["envs"], micro.world.agent_radius_m, micro.world.agent_height_m) as scene:
            grid, regions = occupancy_from_scene(
                scene,
                tuple(spec["footprint"]),
                micro.world.grid_resolution_m,
                micro.world.agent_radius_m,
                spec["ray_top_m"],
            )
        assert regions == 1
        assert np.array_equal(grid.free, stored.free)
        fits = stored.clearance >= micro.world.agent_radius_m
        assert free_components(fits)[0] == 1
        assert np.array_equal(fits, stored.navigable)
        assert spec["occupancy"]["free_m2"] >= micro.world.min_area_m2 * 0.6


def test_houses_have_rooms_doors_furniture_and_meet_the_area(micro, micro_world):
    for house in micro_world["houses"]:
        spec, _ = load_house(micro_world["envs"], house)
        x0, y0, x1, y1 = spec["footprint"]
        assert micro.world.min_area_m2 - 1e-6 <= (x1 - x0) * (y1 - y0) <= micro.world.max_area_m2 + 1e-6
        assert len(spec["rooms"]) >= micro.world.min_rooms
        assert len(spec["doors"]) >= len(spec["rooms"]) - 1
        assert spec["furniture"], "furniture from pybullet_data is placed"


def test_generated_houses_keep_the_params_sizes(micro, micro_world):
    """micro's 2 to 3 rooms, rooms at least 2.4 m a side, 1.3 m corridors, 1 m doors through 0.1 m walls (each
    room holds its half, 0.05 m), at most 1 piece of furniture and 1 of clutter per room."""
    assert (micro.world.min_rooms, micro.world.max_rooms, micro.world.room_min_side_m) == (2, 3, 2.4)
    for house in micro_world["houses"] + micro_world["validation"]:
        spec, grid = load_house(micro_world["envs"], house)
        assert 2 <= len(spec["rooms"]) <= 3
        for room in spec["rooms"]:
            x0, y0, x1, y1 = room["rect"]
            if room["kind"] == "room":
                assert min(x1 - x0, y1 - y0) >= 2.4 - 1e-9
            else:
                assert min(x1 - x0, y1 - y0) == pytest.approx(1.3)
            for wx0, wy0, wx1, wy1 in room["walls"]:
                assert min(wx1 - wx0, wy1 - wy0) == pytest.approx(0.05)
        assert len(spec["furniture"]) <= 2 * sum(room["kind"] == "room" for room in spec["rooms"])
        for door in spec["doors"]:
            assert door["width"] == 1.0
            along = np.array([door["centre"], door["centre"] + 0.65, door["centre"] - 0.65])  # the gap, then the wall
            across = np.full(3, door["position"])
            x, y = (across, along) if door["axis"] == "x" else (along, across)
            row, col = grid.cell_of(x, y)
            inside = (row >= 0) & (row < grid.shape[0]) & (col >= 0) & (col < grid.shape[1])
            free = np.where(
                inside, grid.free[np.clip(row, 0, grid.shape[0] - 1), np.clip(col, 0, grid.shape[1] - 1)], False
            )
            assert list(free) == [True, False, False], (house, door)


def test_tiny_layouts_have_corridors_and_loops(tmp_path):
    from ptm.config import load_params
    from tests.conftest import REPO

    world = load_params(REPO / "params.yaml", "tiny").world
    plans = [generate_plan(world, np.random.default_rng(seed)) for seed in range(12)]
    assert any("corridor" in plan.kinds for plan in plans)
    assert any(len(plan.doors) >= len(plan.rooms) for plan in plans)
    for plan in plans:
        assert 2 <= len(plan.rooms) <= world.max_rooms
        assert sum(room.area for room in plan.rooms) == pytest.approx(plan.footprint.area)


def test_same_seed_gives_the_same_bytes(micro, micro_world, tmp_path):
    again = tmp_path / "envs"
    generate_envs(micro, again, progress=False)
    for path in sorted(micro_world["envs"].rglob("*")):
        if path.is_file():
            twin = again / path.relative_to(micro_world["envs"])
            assert twin.read_bytes() == path.read_bytes(), path.name


def test_train_validation_and_test_textures_and_layouts_are_disjoint(micro, micro_world):
    banks = {
        split: bank_digests(texture_bank(micro.seed, split, micro.world.textures_per_split))
        for split in ("train", "test", "val")
    }
    assert not banks["train"] & banks["test"] and not banks["val"] & (banks["train"] | banks["test"])
    assert len(banks["train"]) == micro.world.textures_per_split
    specs = [load_house(micro_world["envs"], house)[0] for house in micro_world["houses"] + micro_world["validation"]]
    assert [spec["split"] for spec in specs].count("val") == micro.world.validation_houses == 1
    for spec in specs:
        used = {room[key] for room in spec["rooms"] for key in ("wall_texture", "floor_texture", "ceiling_texture")}
        assert all(name.startswith(spec["split"] + "_") for name in used)
    layouts = {json.dumps([room["rect"] for room in spec["rooms"]]) for spec in specs}
    assert len(layouts) == len(specs)


def test_a_regenerated_house_with_changed_params_replaces_the_old(micro, tmp_path):
    envs = tmp_path / "envs"
    first = generate_envs(micro, envs, progress=False)
    bigger = micro.model_copy(update={"world": micro.world.model_copy(update={"furniture_per_room": (2, 2)})})
    second = generate_envs(bigger, envs, progress=False)
    assert first["params_key"] != second["params_key"]
    assert load_house(envs, "train_000")[0]["params_key"] == second["params_key"]


def test_damaged_occupancy_is_detected(micro, micro_world, tmp_path):
    import shutil

    copy = tmp_path / "envs"
    shutil.copytree(micro_world["envs"], copy)
    path = copy / micro_world["houses"][0] / "occupancy.npz"
    path.write_bytes(path.read_bytes()[:-10])
    with pytest.raises(ArtifactError, match="occupancy.npz: missing or does not match"):
        load_house(copy, micro_world["houses"][0])


def _room_mesh(path, partition=([0.1, 2.6, 2.4], [3, 1.3, 1.2])):
    """A 6 x 4 m flat, walled and roofed, with a partition wall (by default at x = 3 up to y = 2.6: a gap to pass)."""
    floor = trimesh.creation.box(extents=[6, 4, 0.1])
    floor.apply_translation([3, 2, -0.05])
    walls = []
    for extents, centre in (
        ([6, 0.1, 2.4], [3, 0.05, 1.2]),
        ([6, 0.1, 2.4], [3, 3.95, 1.2]),
        ([0.1, 4, 2.4], [0.05, 2, 1.2]),
        ([0.1, 4, 2.4], [5.95, 2, 1.2]),
        partition,
    ):
        wall = trimesh.creation.box(extents=extents)
        wall.apply_translation(centre)
        walls.append(wall)
    ceiling = trimesh.creation.box(extents=[6, 4, 0.1])
    ceiling.apply_translation([3, 2, 2.45])
    trimesh.util.concatenate([floor, ceiling, *walls]).export(path)


def test_obj_mesh_loads_as_a_scene_with_ray_cast_occupancy(micro, tmp_path):
    mesh = tmp_path / "flat.obj"
    _room_mesh(mesh)
    spec, grid = import_mesh(mesh, "flat", "test", micro.world, tmp_path / "envs", floor_z=0.0)
    assert spec["kind"] == "mesh" and spec["occupancy"]["regions_at_agent_radius"] == 1
    assert 12 < spec["occupancy"]["free_m2"] < 24
    assert grid.is_navigable(1.5, 2.0) and grid.is_navigable(4.5, 2.0)
    assert not grid.is_navigable(3.0, 1.0)  # the partition wall
    with Scene(spec, tmp_path / "envs", micro.world.agent_radius_m, micro.world.agent_height_m) as scene:
        assert scene.collides(3.0, 1.0) and not scene.collides(1.5, 2.0)
        panorama = PanoramaCamera(micro.camera).panorama(scene, 1.5, 2.0, 0.0)
    assert panorama.std() > 5, "the mesh is visible to the camera"


def test_mesh_materials_travel_with_the_house(micro, tmp_path):
    mesh = tmp_path / "flat.obj"
    _room_mesh(mesh)
    (tmp_path / "flat.mtl").write_text("newmtl wall\nKd 0.8 0.2 0.2\nmap_Kd wall.png\n")
    (tmp_path / "wall.png").write_bytes(b"not really a png, only copied")
    mesh.write_text("mtllib flat.mtl\n" + mesh.read_text())
    import_mesh(mesh, "flat", "test", micro.world, tmp_path / "envs", floor_z=0.0)
    assert (tmp_path / "envs" / "flat" / "flat.mtl").is_file() and (tmp_path / "envs" / "flat" / "wall.png").is_file()
    (tmp_path / "flat.mtl").unlink()
    with pytest.raises(FileNotFoundError, match="names material library flat.mtl, which is missing"):
        import_mesh(mesh, "flat2", "test", micro.world, tmp_path / "envs", floor_z=0.0)


def test_a_failed_import_leaves_the_house_of_that_name_as_it_was(micro, tmp_path):
    mesh = tmp_path / "flat.obj"
    _room_mesh(mesh)
    import_mesh(mesh, "flat", "test", micro.world, tmp_path / "envs", floor_z=0.0)
    house = tmp_path / "envs" / "flat"
    before = {path.name: path.read_bytes() for path in house.iterdir() if path.is_file()}
    garbage = tmp_path / "garbage.obj"
    garbage.write_text("this is not a mesh\n")
    with pytest.raises(ValueError, match="garbage.obj"):
        import_mesh(garbage, "flat", "test", micro.world, tmp_path / "envs")
    assert {path.name: path.read_bytes() for path in house.iterdir() if path.is_file()} == before
    assert sorted(path.name for path in (tmp_path / "envs").iterdir()) == ["flat"]  # no staging folder left
    spec, _ = load_house(tmp_path / "envs", "flat")
    assert spec["name"] == "flat" and spec["mesh"]["source"] == "flat.obj"


def test_a_mesh_in_two_separate_rooms_keeps_the_larger_with_a_warning(micro, tmp_path, caplog):
    mesh = tmp_path / "split.obj"
    _room_mesh(mesh, partition=([0.1, 4, 2.4], [2, 2, 1.2]))  # closed wall at x = 2: rooms of 2 x 4 m and 4 x 4 m
    with caplog.at_level("WARNING", logger="ptm.sim.house"):
        spec, grid = import_mesh(mesh, "split", "test", micro.world, tmp_path / "envs", floor_z=0.0)
    assert spec["occupancy"]["regions_at_agent_radius"] == 2
    assert grid.is_navigable(4.0, 2.0) and not grid.is_navigable(1.0, 2.0)
    assert "split.obj: free space falls into 2 separate regions" in caplog.text
    assert load_house(tmp_path / "envs", "split")[0]["occupancy"]["regions_at_agent_radius"] == 2


def test_missing_and_unreadable_meshes_are_clear_errors(micro, tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.obj: no such mesh file"):
        import_mesh(tmp_path / "nope.obj", "x", "test", micro.world, tmp_path / "envs")
    garbage = tmp_path / "garbage.obj"
    garbage.write_text("this is not a mesh\n")
    with pytest.raises(ValueError, match="garbage.obj: (the mesh has no triangle faces|unreadable mesh)"):
        import_mesh(garbage, "x", "test", micro.world, tmp_path / "envs")
    other = tmp_path / "scene.ply"
    other.write_text("ply\n")
    with pytest.raises(ValueError, match="expected a Wavefront .obj"):
        import_mesh(other, "x", "test", micro.world, tmp_path / "envs")


def test_the_params_meshes_are_imported_beside_the_generated_houses_on_every_run(micro, micro_world, tmp_path):
    assert micro_world["meshes"] == ["apartment"]
    spec, grid = load_house(micro_world["envs"], "apartment")
    assert (
        spec["kind"] == "mesh" and spec["mesh"]["up_axis"] == "y" and spec["occupancy"]["regions_at_agent_radius"] == 1
    )
    assert spec["footprint"] == pytest.approx([0.0, 0.0, 8.0, 6.0], abs=0.06)  # 8 x 6 m, y-up file read as z-up
    assert grid.is_navigable(2.0, 2.0) and not grid.is_navigable(4.0, 4.0)  # a room, and the wall at x = 4
    index = generate_envs(micro, tmp_path / "envs", progress=False, base_dir=REPO)
    again = generate_envs(micro, tmp_path / "envs", progress=False, base_dir=REPO)
    assert index["splits"]["mesh"] == again["splits"]["mesh"] == ["apartment"]  # a re-run keeps the mesh
    assert (tmp_path / "envs" / "apartment" / "atlas.png").is_file()  # its texture came along
