"""Table 4: localization accuracy (the chosen vertex within 1.5 m), plain and with R cross-checks.

A k-way cross-check rolls the query panorama by k equally spaced angles; a candidate vertex is accepted
when R's estimates, corrected by the roll, agree within the tolerance (a correct localization aligns in
every direction). Candidates are tried in order of L; when none agrees, the best-L vertex stands.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ptm.config import Params
from ptm.data.observations import Observation
from ptm.experiments.common import Evaluation, ptm_snapshots, sptm_map
from ptm.experiments.measures import explored_mask
from ptm.memory.graph import TopoMap
from ptm.models.components import Reachability, Rotation
from ptm.sim.camera import roll
from ptm.sim.geometry import Pose, wrap_angle

PAPER = {  # localization accuracy (%) at exploration lengths 500 / 1000 / 2000
    "SPTM": (91.0, 84.2, 85.3),
    "Ours": (95.2, 96.2, 95.8),
    "Ours 2-way crs-vali": (98.2, 98.1, 97.3),
    "Ours 4-way crs-vali": (98.9, 98.2, 98.5),
}


def rotated(observation: Observation, angle: float) -> Observation:
    """The observation after turning in place by `angle` (its panorama and embedding row rolled)."""
    pose = observation.true_pose
    panorama = roll(observation.panorama, angle) if observation.panorama is not None else None
    embedding = observation.embedding
    if embedding is not None:
        embedding = np.roll(embedding, -int(round(angle / (2 * math.pi) * len(embedding))), axis=0)
    return Observation(panorama, Pose(pose.x, pose.y, wrap_angle(pose.theta + angle)), embedding)


def localize_checked(topo: TopoMap, reach: Reachability, rotation: Rotation, query: Observation, ways: int,
                     tolerance: float, candidates: int) -> int:
    """The best-L vertex whose R estimates agree over `ways` rolls of the query (ways = 1: plain argmax)."""
    vertices = topo.vertices
    scores = reach.scores(query, [topo.observations[vertex] for vertex in vertices])
    order = [vertices[index] for index in np.argsort(-scores, kind="stable")[:candidates]]
    if ways <= 1:
        return order[0]
    angles = [2 * math.pi * k / ways for k in range(ways)]
    for vertex in order:
        target = topo.observations[vertex]
        turned = rotation.rotations([(rotated(query, angle), target) for angle in angles])
        estimates = [wrap_angle(estimate + angle) for estimate, angle in zip(turned, angles)]
        if all(abs(wrap_angle(estimate - estimates[0])) <= tolerance for estimate in estimates[1:]):
            return vertex
    return order[0]


def table4(params: Params, data_dir: Path, progress: bool = False) -> pd.DataFrame:
    """Table 4 as a DataFrame (one row per method and exploration length).

    Queries are lattice nodes at random headings, drawn among the places the exploration prefix has
    explored (accuracy_pct, the paper's setting as we read it) and over the whole house
    (accuracy_house_pct); the map's coverage of explored space sits beside them.
    """
    evaluation = Evaluation(params, Path(data_dir), progress=progress)
    nav, lengths = params.nav, list(params.explore.lengths)
    evaluation.expect("table4", params.explore.sequences_per_house * len(lengths) * 4 * 2 * nav.localization_samples,
                      "query")
    tolerance = math.radians(nav.cross_check_tolerance_deg)
    rows = []
    try:
        for context in evaluation.houses():
            nodes = context.truth.lattice.positions
            for sequence, steps in evaluation.sequences(context):
                rng = np.random.default_rng(np.random.SeedSequence(params.seed, spawn_key=(37, sequence)))
                snapshots = ptm_snapshots(context, steps, params.theta.shortcut,
                                          params.theta.sparsify, lengths)
                for length in lengths:
                    explored = np.flatnonzero(explored_mask(nodes, steps[:length], params.explore.explored_radius_m))
                    picks = {"explored": rng.choice(explored, size=nav.localization_samples),
                             "house": rng.integers(len(nodes), size=nav.localization_samples)}
                    setups = {"SPTM": (sptm_map(context, steps[:length], 1.0), context.reach(sptm=True), 1)}
                    for label, ways in (("Ours", 1), ("Ours 2-way crs-vali", 2), ("Ours 4-way crs-vali", 4)):
                        setups[label] = (snapshots[length], context.reach(), ways)
                    for method, (topo, reach, ways) in setups.items():
                        rotation = context.rotation(seed=sequence)
                        coverage = context.measures(topo, steps[:length])["coverage_pct"]
                        for space, chosen in picks.items():
                            for pick in chosen:
                                query = context.observe(Pose(*nodes[pick], rng.uniform(-math.pi, math.pi)))
                                vertex = localize_checked(topo, reach, rotation, query, ways, tolerance,
                                                          nav.cross_check_candidates)
                                error = topo.observations[vertex].true_pose.distance(query.true_pose)
                                rows.append({"method": method, "length": length, "house": context.name,
                                             "space": space, "correct": error <= nav.localization_radius_m,
                                             "error_m": error, "vertices": len(topo), "coverage_pct": coverage})
                                evaluation.advance()
    finally:
        evaluation.close()
    frame = pd.DataFrame(rows)
    explored, house = frame[frame["space"] == "explored"], frame[frame["space"] == "house"]
    table = explored.groupby(["method", "length"], sort=False).agg(
        accuracy_pct=("correct", lambda s: 100.0 * s.mean()), median_error_m=("error_m", "median"),
        vertices=("vertices", "mean"), coverage_pct=("coverage_pct", "mean"),
        queries=("correct", "size")).reset_index()
    table["accuracy_house_pct"] = house.groupby(["method", "length"], sort=False)["correct"].mean().to_numpy() * 100
    table["paper_accuracy_pct"] = [PAPER[method][lengths.index(length)] if len(lengths) == 3 else None
                                   for method, length in zip(table["method"], table["length"])]
    table["radius_m"] = nav.localization_radius_m
    table["queries_in"] = "explored space (accuracy_pct); whole house (accuracy_house_pct)"
    table["components"] = evaluation.label
    return table
