"""Procedural floor plans: a rectangular footprint cut into rooms (and a corridor), joined by doors.

Pure geometry, no simulator: a plan is rooms (axis-aligned rectangles) and doors (gaps in the wall
shared by two rooms). Doors follow a random spanning tree of the room adjacency graph, so every room is
reachable, plus extra doors that close loops.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ptm.config import WorldParams
from ptm.errors import InputError

_EPS = 1e-6
DOOR_MARGIN_M = 0.3


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle [x0, x1] x [y0, y1] in metres."""

    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def width(self) -> float:
        return self.x1 - self.x0

    @property
    def height(self) -> float:
        return self.y1 - self.y0

    @property
    def area(self) -> float:
        return self.width * self.height


@dataclass(frozen=True)
class Door:
    """A gap of `width` centred at `centre` along the wall shared by rooms `a` and `b`."""

    a: int
    b: int
    axis: str  # "x": the wall is vertical (constant x); "y": horizontal (constant y)
    position: float  # the wall's constant coordinate
    centre: float  # along the wall
    width: float


@dataclass
class FloorPlan:
    """Rooms, their kinds ("room" or "corridor") and the doors between them."""

    footprint: Rect
    rooms: list[Rect]
    kinds: list[str]
    doors: list[Door] = field(default_factory=list)


def _split(rect: Rect, rng: np.random.Generator, min_side: float) -> tuple[Rect, Rect] | None:
    vertical = rect.width >= rect.height
    length = rect.width if vertical else rect.height
    if length < 2 * min_side:
        return None
    cut = rng.uniform(min_side, length - min_side)
    if vertical:
        return Rect(rect.x0, rect.y0, rect.x0 + cut, rect.y1), Rect(rect.x0 + cut, rect.y0, rect.x1, rect.y1)
    return Rect(rect.x0, rect.y0, rect.x1, rect.y0 + cut), Rect(rect.x0, rect.y0 + cut, rect.x1, rect.y1)


def _bsp(region: Rect, count: int, rng: np.random.Generator, min_side: float) -> list[Rect]:
    rooms = [region]
    while len(rooms) < count:
        order = sorted(range(len(rooms)), key=lambda index: -rooms[index].area)
        for index in order:
            halves = _split(rooms[index], rng, min_side)
            if halves is not None:
                rooms[index : index + 1] = list(halves)
                break
        else:
            break
    return rooms


def _shared_wall(a: Rect, b: Rect, min_overlap: float) -> tuple[str, float, float, float] | None:
    """The wall two rooms share as (axis, position, lo, hi), or None when they share none long enough."""
    if abs(a.x1 - b.x0) < _EPS or abs(a.x0 - b.x1) < _EPS:
        axis, position = "x", a.x1 if abs(a.x1 - b.x0) < _EPS else a.x0
        lo, hi = max(a.y0, b.y0), min(a.y1, b.y1)
    elif abs(a.y1 - b.y0) < _EPS or abs(a.y0 - b.y1) < _EPS:
        axis, position = "y", a.y1 if abs(a.y1 - b.y0) < _EPS else a.y0
        lo, hi = max(a.x0, b.x0), min(a.x1, b.x1)
    else:
        return None
    return (axis, position, lo, hi) if hi - lo >= min_overlap else None


def _place_doors(rooms: list[Rect], kinds: list[str], params: WorldParams, rng: np.random.Generator) -> list[Door]:
    min_overlap = params.door_width_m + 2 * DOOR_MARGIN_M
    walls = {}
    for i in range(len(rooms)):
        for j in range(i + 1, len(rooms)):
            shared = _shared_wall(rooms[i], rooms[j], min_overlap)
            if shared is not None:
                walls[(i, j)] = shared
    edges = list(walls)
    rng.shuffle(edges)
    # Corridor links first, so a corridor really is the spine it is meant to be.
    edges.sort(key=lambda edge: 0 if "corridor" in (kinds[edge[0]], kinds[edge[1]]) else 1)
    parent = list(range(len(rooms)))

    def find(node: int) -> int:
        while parent[node] != node:
            parent[node] = parent[parent[node]]
            node = parent[node]
        return node

    chosen = []
    for i, j in edges:
        root_i, root_j = find(i), find(j)
        if root_i != root_j:
            parent[root_i] = root_j
            chosen.append((i, j))
        elif rng.random() < params.extra_door_prob:
            chosen.append((i, j))
    if len({find(index) for index in range(len(rooms))}) != 1:
        raise InputError("floor plan has rooms no door can reach")
    doors = []
    half = params.door_width_m / 2
    for i, j in sorted(chosen):
        axis, position, lo, hi = walls[(i, j)]
        centre = rng.uniform(lo + DOOR_MARGIN_M + half, hi - DOOR_MARGIN_M - half)
        doors.append(Door(i, j, axis, position, centre, params.door_width_m))
    return doors


def generate_plan(params: WorldParams, rng: np.random.Generator) -> FloorPlan:
    """A floor plan with area in [min_area_m2, max_area_m2] and min_rooms..max_rooms rooms."""
    area = rng.uniform(params.min_area_m2, params.max_area_m2)
    aspect = rng.uniform(1.0, 1.6)
    width = float(np.sqrt(area * aspect))
    height = float(area / width)
    footprint = Rect(0.0, 0.0, width, height)
    room_count = int(rng.integers(params.min_rooms, params.max_rooms + 1))
    min_side = params.room_min_side_m
    corridor = params.corridor_width_m
    if corridor > 0 and room_count >= 4 and max(width, height) >= 2 * min_side + corridor:
        along_x = width >= height
        span = width if along_x else height
        start = rng.uniform(min_side, span - min_side - corridor)
        if along_x:
            halves = [Rect(0, 0, start, height), Rect(start + corridor, 0, width, height)]
            spine = Rect(start, 0, start + corridor, height)
        else:
            halves = [Rect(0, 0, width, start), Rect(0, start + corridor, width, height)]
            spine = Rect(0, start, width, start + corridor)
        first = max(1, round((room_count - 1) * halves[0].area / (halves[0].area + halves[1].area)))
        rooms = _bsp(halves[0], first, rng, min_side) + _bsp(halves[1], room_count - 1 - first, rng, min_side)
        rooms.append(spine)
        kinds = ["room"] * (len(rooms) - 1) + ["corridor"]
    else:
        rooms = _bsp(footprint, room_count, rng, min_side)
        kinds = ["room"] * len(rooms)
    return FloorPlan(footprint, rooms, kinds, _place_doors(rooms, kinds, params, rng))


def wall_boxes(plan: FloorPlan, room: int, thickness: float) -> list[Rect]:
    """Wall slabs lining the inside of one room, with gaps where its doors are."""
    rect = plan.rooms[room]
    inner = thickness / 2
    sides = {
        ("y", rect.y0): (rect.x0, rect.x1, lambda lo, hi: Rect(lo, rect.y0, hi, rect.y0 + inner)),
        ("y", rect.y1): (rect.x0, rect.x1, lambda lo, hi: Rect(lo, rect.y1 - inner, hi, rect.y1)),
        ("x", rect.x0): (rect.y0, rect.y1, lambda lo, hi: Rect(rect.x0, lo, rect.x0 + inner, hi)),
        ("x", rect.x1): (rect.y0, rect.y1, lambda lo, hi: Rect(rect.x1 - inner, lo, rect.x1, hi)),
    }
    boxes = []
    for (axis, position), (start, stop, make) in sides.items():
        gaps = sorted(
            (door.centre - door.width / 2, door.centre + door.width / 2)
            for door in plan.doors
            if room in (door.a, door.b) and door.axis == axis and abs(door.position - position) < _EPS
        )
        cursor = start
        for gap_lo, gap_hi in gaps:
            if gap_lo > cursor + _EPS:
                boxes.append(make(cursor, gap_lo))
            cursor = max(cursor, gap_hi)
        if stop > cursor + _EPS:
            boxes.append(make(cursor, stop))
    return boxes


def door_keepouts(plan: FloorPlan, depth: float) -> list[Rect]:
    """Rectangles in front of and behind each door that furniture must leave free."""
    zones = []
    for door in plan.doors:
        lo, hi = door.centre - door.width / 2 - 0.1, door.centre + door.width / 2 + 0.1
        if door.axis == "x":
            zones.append(Rect(door.position - depth, lo, door.position + depth, hi))
        else:
            zones.append(Rect(lo, door.position - depth, hi, door.position + depth))
    return zones
