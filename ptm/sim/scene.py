"""A house loaded into its own pybullet client: textured rooms, furniture, or a user's triangle mesh.

Walls and floors are boxes for collision and textured meshes for looks (texture coordinates in metres,
so a pattern keeps its real size on any wall). Ceilings are visual only, which lets occupancy rays come
down from above the walls. The agent is a collision-only cylinder; `collides` asks pybullet whether it
touches anything at a position.
"""

from __future__ import annotations

import math
from importlib.machinery import ExtensionFileLoader
from pathlib import Path
from typing import Any, cast

import numpy as np
import pybullet as p
import pybullet_data

from ptm.errors import InputError, MissingFile
from ptm.io import write_bytes_atomic

FLOOR_TOLERANCE_M = 0.02
CLOSEST = -1  # pybullet's reportHitNumber for the nearest hit
WALL_TILE_M = 1.25
FLOOR_TILE_M = 1.0

_FACES = (  # (normal axis, sign): the six faces of a box
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (2, 1),
    (2, -1),
)


def box_mesh(lo: np.ndarray, hi: np.ndarray, tile: float) -> tuple[list, list, list, list]:
    """Vertices, triangle indices, uvs and normals of a box with outward faces, uvs in units of `tile` m."""
    vertices: list[list[float]] = []
    indices: list[int] = []
    uvs: list[list[float]] = []
    normals: list[list[float]] = []
    for axis, sign in _FACES:
        u_axis, v_axis = (axis + 1) % 3, (axis + 2) % 3
        if sign < 0:
            u_axis, v_axis = v_axis, u_axis
        base = len(vertices)
        for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
            corner = lo.copy()
            corner[axis] = hi[axis] if sign > 0 else lo[axis]
            corner[u_axis] = hi[u_axis] if du else lo[u_axis]
            corner[v_axis] = hi[v_axis] if dv else lo[v_axis]
            vertices.append(corner.tolist())
            uvs.append([corner[u_axis] / tile, corner[v_axis] / tile])
            normal = [0.0, 0.0, 0.0]
            normal[axis] = float(sign)
            normals.append(normal)
        indices += [base, base + 1, base + 2, base, base + 2, base + 3]
    return vertices, indices, uvs, normals


def obj_text(boxes: list[tuple[np.ndarray, np.ndarray]], tile: float) -> str:
    """A Wavefront OBJ of boxes with outward faces and metre-scaled texture coordinates.

    Visual meshes go through files rather than vertex lists: pybullet's EGL renderer crashes on
    vertex-list meshes, and both renderers then load the very same geometry.
    """
    lines, offset = [], 1
    for lo, hi in boxes:
        vertices, indices, uvs, normals = box_mesh(lo, hi, tile)
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
        lines += [f"vt {u:.6f} {v:.6f}" for u, v in uvs]
        lines += [f"vn {x:.1f} {y:.1f} {z:.1f}" for x, y, z in normals]
        for first in range(0, len(indices), 3):
            corners = [offset + index for index in indices[first : first + 3]]
            lines.append("f " + " ".join(f"{corner}/{corner}/{corner}" for corner in corners))
        offset += len(vertices)
    return "\n".join(lines) + "\n"


def room_boxes(spec: dict[str, Any], room: dict[str, Any]) -> dict[str, list[tuple[np.ndarray, np.ndarray]]]:
    """The floor, ceiling and wall boxes of one room of a house spec."""
    x0, y0, x1, y1 = room["rect"]
    height = spec["wall_height_m"]
    return {
        "floor": [(np.array([x0, y0, -0.05]), np.array([x1, y1, 0.0]))],
        "ceiling": [(np.array([x0, y0, height]), np.array([x1, y1, height + 0.05]))],
        "walls": [(np.array([a, b, 0.0]), np.array([c, d, height])) for a, b, c, d in room["walls"]],
    }


SURFACE_TILES = {"floor": FLOOR_TILE_M, "ceiling": FLOOR_TILE_M, "walls": WALL_TILE_M}
SURFACE_TEXTURES = {"floor": "floor_texture", "ceiling": "ceiling_texture", "walls": "wall_texture"}


def write_room_meshes(spec: dict[str, Any], house_dir: Path) -> None:
    """Write each room's floor, ceiling and walls as OBJ files and name them in the spec."""
    for number, room in enumerate(spec["rooms"]):
        room["meshes"] = {}
        for part, boxes in room_boxes(spec, room).items():
            if boxes:
                name = f"meshes/room{number:02d}_{part}.obj"
                write_bytes_atomic(house_dir / name, obj_text(boxes, SURFACE_TILES[part]).encode())
                room["meshes"][part] = name


class Scene:
    """One house in one pybullet DIRECT client."""

    def __init__(
        self, spec: dict[str, Any], envs_dir: Path, agent_radius: float, agent_height: float, renderer: str = "tiny"
    ) -> None:
        self.spec = spec
        self.client = p.connect(p.DIRECT)
        p.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
        self.renderer = renderer
        if renderer == "egl":
            self._load_egl()
        self.floor_bodies: set[int] = set()
        self._textures: dict[str, int] = {}
        self._envs_dir = Path(envs_dir)
        if spec["kind"] == "mesh":
            self._load_mesh(spec["mesh"])
        else:
            self._load_rooms(spec)
            for item in spec["furniture"]:
                self.add_furniture(item)
        self.agent_radius = agent_radius
        self.agent_height = agent_height
        shape = p.createCollisionShape(
            p.GEOM_CYLINDER, radius=agent_radius, height=agent_height, physicsClientId=self.client
        )
        self.agent = p.createMultiBody(0, shape, -1, [0, 0, -10], physicsClientId=self.client)

    def _load_egl(self) -> None:
        import pkgutil

        loader = pkgutil.get_loader("eglRenderer")
        if loader is None:
            raise RuntimeError("renderer 'egl' asked for, but pybullet's eglRenderer plugin is not installed")
        # an extension module's loader, which has get_filename (pkgutil's protocol leaves it out)
        filename = cast(ExtensionFileLoader, loader).get_filename()
        p.loadPlugin(filename, "_eglRendererPlugin", physicsClientId=self.client)

    def _texture(self, name: str) -> int:
        if name not in self._textures:
            path = self._envs_dir / "textures" / name
            if not path.is_file():
                raise MissingFile(f"{path}: texture named by house {self.spec['name']} is missing")
            self._textures[name] = p.loadTexture(str(path), physicsClientId=self.client)
        return self._textures[name]

    def _static_body(
        self, mesh_file: str, boxes: list[tuple[np.ndarray, np.ndarray]], texture: str, collide: bool
    ) -> int:
        path = self._envs_dir / self.spec["name"] / mesh_file
        if not path.is_file():
            raise MissingFile(f"{path}: mesh named by house {self.spec['name']} is missing")
        visual = p.createVisualShape(p.GEOM_MESH, fileName=str(path), physicsClientId=self.client)
        collision = -1
        if collide:
            collision = p.createCollisionShapeArray(
                [p.GEOM_BOX] * len(boxes),
                halfExtents=[((hi - lo) / 2).tolist() for lo, hi in boxes],
                collisionFramePositions=[((hi + lo) / 2).tolist() for lo, hi in boxes],
                physicsClientId=self.client,
            )
        body = p.createMultiBody(0, collision, visual, [0, 0, 0], physicsClientId=self.client)
        p.changeVisualShape(
            body, -1, textureUniqueId=self._texture(texture), rgbaColor=[1, 1, 1, 1], physicsClientId=self.client
        )
        return body

    def _load_rooms(self, spec: dict[str, Any]) -> None:
        for room in spec["rooms"]:
            for part, boxes in room_boxes(spec, room).items():
                if boxes:
                    body = self._static_body(
                        room["meshes"][part], boxes, room[SURFACE_TEXTURES[part]], collide=part != "ceiling"
                    )
                    if part == "floor":
                        self.floor_bodies.add(body)

    def _load_mesh(self, mesh: dict[str, Any]) -> None:
        path = str(self._envs_dir / self.spec["name"] / mesh["file"])
        collision = p.createCollisionShape(
            p.GEOM_MESH, fileName=path, flags=p.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=self.client
        )
        visual = p.createVisualShape(p.GEOM_MESH, fileName=path, physicsClientId=self.client)
        if collision < 0 or visual < 0:
            raise InputError(f"{path}: pybullet could not load this mesh")
        p.createMultiBody(0, collision, visual, [0, 0, 0], physicsClientId=self.client)

    def add_furniture(self, item: dict[str, Any]) -> list[int]:
        """Load one furniture item (urdf or sdf from pybullet_data) at its pose; returns its bodies."""
        if item["loader"] == "sdf":
            bodies = list(p.loadSDF(item["asset"], globalScaling=item["scale"], physicsClientId=self.client))
        else:
            bodies = [
                p.loadURDF(item["asset"], useFixedBase=True, globalScaling=item["scale"], physicsClientId=self.client)
            ]
        self.place(bodies, item["position"], item["yaw"])
        return bodies

    def place(self, bodies: list[int], position: list[float], yaw: float) -> None:
        """Put bodies at a position with a heading."""
        orientation = p.getQuaternionFromEuler([0, 0, yaw])
        for body in bodies:
            p.resetBasePositionAndOrientation(body, position, orientation, physicsClientId=self.client)

    def body_aabb(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """The world AABB of a body over all its links."""
        lows, highs = [], []
        for link in range(-1, p.getNumJoints(body, physicsClientId=self.client)):
            low, high = p.getAABB(body, link, physicsClientId=self.client)
            lows.append(low)
            highs.append(high)
        return np.min(lows, axis=0), np.max(highs, axis=0)

    def remove_bodies(self, bodies: list[int]) -> None:
        """Take bodies out of the scene."""
        for body in bodies:
            p.removeBody(body, physicsClientId=self.client)

    def collides(self, x: float, y: float) -> bool:
        """Whether the agent's cylinder, standing at (x, y), touches a wall, furniture or mesh."""
        return any(
            p.getClosestPoints(self.agent, body, 0.0, physicsClientId=self.client)
            for body in self._bodies_near(x, y, 0.0)
        )

    def clearance(self, x: float, y: float, reach: float) -> float:
        """How far the agent's cylinder, standing at (x, y), is from the nearest thing it can touch, or `reach`
        when nothing comes within `reach` metres: the cylinder moves that far sideways without touching anything."""
        return min(
            (
                point[8]
                for body in self._bodies_near(x, y, reach)
                for point in p.getClosestPoints(self.agent, body, reach, physicsClientId=self.client)
            ),
            default=reach,
        )

    def _bodies_near(self, x: float, y: float, reach: float) -> set[int]:
        """Stand the agent at (x, y); the bodies (floors aside) whose bounding boxes come within `reach` of it."""
        z = FLOOR_TOLERANCE_M + self.agent_height / 2
        p.resetBasePositionAndOrientation(self.agent, [x, y, z], [0, 0, 0, 1], physicsClientId=self.client)
        r = self.agent_radius + reach
        nearby = (
            p.getOverlappingObjects(
                [x - r, y - r, FLOOR_TOLERANCE_M],
                [x + r, y + r, z + self.agent_height / 2],
                physicsClientId=self.client,
            )
            or []
        )
        return {body for body, _ in nearby} - {self.agent} - self.floor_bodies

    def ray_hits(self, starts: np.ndarray, ends: np.ndarray, hit_number: int = 0) -> np.ndarray:
        """World points (N, 3) where rays from `starts` to `ends` hit something (NaN rows where not).

        `hit_number` k >= 0 asks for the k-th hit of all along each ray (pybullet's order, not sorted);
        CLOSEST asks for the nearest.
        """
        points = np.full((len(starts), 3), np.nan)
        batch = 16384
        for first in range(0, len(starts), batch):
            hits = p.rayTestBatch(
                starts[first : first + batch].tolist(),
                ends[first : first + batch].tolist(),
                reportHitNumber=hit_number,
                physicsClientId=self.client,
            )
            for offset, hit in enumerate(hits):
                if hit[0] >= 0 and hit[0] != self.agent:
                    points[first + offset] = hit[3]
        return points

    def ray_heights(self, xs: np.ndarray, ys: np.ndarray, top: float, bottom: float = -0.1) -> np.ndarray:
        """Height of the highest surface hit by vertical rays from `top` down to `bottom` (NaN where none).

        The closest hit, not pybullet's first-reported one: a mesh whose floor is a slab has two faces on
        each ray, reported in no fixed order.
        """
        starts = np.stack([xs, ys, np.full(len(xs), top)], axis=1)
        ends = np.stack([xs, ys, np.full(len(xs), bottom)], axis=1)
        return self.ray_hits(starts, ends, CLOSEST)[:, 2]

    def render(
        self,
        eye: tuple[float, float, float],
        yaw: float,
        width: int,
        height: int,
        vertical_fov_deg: float,
        near: float,
        far: float,
    ) -> np.ndarray:
        """One pinhole RGB image (height, width, 3) looking along `yaw`, level with the floor."""
        target = (eye[0] + math.cos(yaw), eye[1] + math.sin(yaw), eye[2])
        view = p.computeViewMatrix(eye, target, [0, 0, 1], physicsClientId=self.client)
        projection = p.computeProjectionMatrixFOV(
            vertical_fov_deg, width / height, near, far, physicsClientId=self.client
        )
        renderer = p.ER_BULLET_HARDWARE_OPENGL if self.renderer == "egl" else p.ER_TINY_RENDERER
        _, _, rgba, _, _ = p.getCameraImage(
            width,
            height,
            view,
            projection,
            renderer=renderer,
            shadow=0,
            lightDirection=[0.3, 0.5, 1.0],
            lightAmbientCoeff=0.65,
            lightDiffuseCoeff=0.4,
            lightSpecularCoeff=0.0,
            flags=p.ER_NO_SEGMENTATION_MASK,
            physicsClientId=self.client,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]

    def close(self) -> None:
        """Disconnect the client."""
        if self.client >= 0:
            p.disconnect(self.client)
            self.client = -1

    def __enter__(self) -> Scene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
