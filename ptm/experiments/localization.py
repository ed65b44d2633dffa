"""Localization experiments (Table 4): localization accuracy (the chosen vertex within 1.5 m), plain and with R cross-checks.

A k-way cross-check rolls the query panorama by k angles and asks R each time; a candidate vertex is
accepted when R's estimates, corrected by the roll, agree within the tolerance (a correct localization
aligns in every direction). Candidates are tried in order of L; when none agrees, the best-L vertex stands.

The k rolls are spaced evenly within one of R's first-round sectors (90 degrees / k apart: 0 and 45
degrees for 2-way; 0, 22.5, 45 and 67.5 for 4-way), our reading of "2-way and 4-way cross matching":
rolls spread over the whole circle (0 and 180 degrees) would show R its four first-round views again in
another order, and an R that scores each candidate view with one shared head (the paper's, and ours)
then shifts its estimate by exactly the roll, so the check could never fail. Rolls within a sector show
R other views in every round.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
import pandas as pd

from ptm.data.observations import Observation, Step
from ptm.experiments.common import Evaluation
from ptm.experiments.context import HouseContext
from ptm.experiments.evaluators import load_method
from ptm.experiments.measures import explored_mask
from ptm.experiments.methods import method_maps
from ptm.experiments.result import Outcome, units_frame
from ptm.experiments.spec import ExperimentSpec
from ptm.memory.graph import TopoMap
from ptm.models.components import Reachability, Rotation
from ptm.models.lockstep import in_lockstep
from ptm.sim.camera import roll
from ptm.sim.geometry import Pose, wrap_angle


def rotated(observation: Observation, angle: float) -> Observation:
    """The observation after turning in place by `angle` (its panorama and embedding rows rolled)."""
    pose = observation.true_pose
    panorama = roll(observation.panorama, angle) if observation.panorama is not None else None

    def turned(row: np.ndarray) -> np.ndarray:
        return np.roll(row, -int(round(angle / (2 * math.pi) * len(row))), axis=0)

    embedding = turned(observation.embedding) if observation.embedding is not None else None
    own = {network: turned(row) for network, row in observation.own_embeddings.items()}
    return Observation(panorama, Pose(pose.x, pose.y, wrap_angle(pose.theta + angle)), embedding, own)


def cross_check_angles(ways: int) -> list[float]:
    """The query's rolls for a `ways`-way cross-check: evenly spaced within one 90-degree first-round sector."""
    return [0.5 * math.pi * k / ways for k in range(ways)]


def localize_checked(
    topo: TopoMap,
    reach: Reachability,
    rotation: Rotation,
    query: Observation,
    ways: int,
    tolerance: float,
    candidates: int,
) -> int:
    """The best-L vertex whose R estimates agree over `ways` rolls of the query (ways = 1: plain argmax)."""
    vertices = topo.vertices
    scores = reach.scores(query, [topo.observations[vertex] for vertex in vertices])
    order = [vertices[index] for index in np.argsort(-scores, kind="stable")[:candidates]]
    if ways <= 1:
        return order[0]
    angles = cross_check_angles(ways)
    for vertex in order:
        target = topo.observations[vertex]
        turned = rotation.rotations([(rotated(query, angle), target) for angle in angles])
        estimates = [wrap_angle(estimate + angle) for estimate, angle in zip(turned, angles)]
        if all(abs(wrap_angle(estimate - estimates[0])) <= tolerance for estimate in estimates[1:]):
            return vertex
    return order[0]


def house_queries(
    evaluation: Evaluation, context: HouseContext, spec: ExperimentSpec, lengths: list[int]
) -> list[dict]:
    """One house's queries: every method at every length answers the same ones. With learned components and
    `parallel.lockstep`, a sequence's queries are answered side by side, their networks' products batched
    (`ptm.models.lockstep`); an oracle draws its noise in the order asked, so oracle queries go one by one."""
    params = evaluation.params
    side_by_side = params.parallel.lockstep and context.components.kind == "learned"
    rows = []
    for sequence, steps in evaluation.sequences(context):
        tasks = _sequence_queries(evaluation, context, spec, lengths, sequence, steps)
        rows += in_lockstep(tasks) if side_by_side else [task() for task in tasks]
    return rows


def _sequence_queries(
    evaluation: Evaluation,
    context: HouseContext,
    spec: ExperimentSpec,
    lengths: list[int],
    sequence: int,
    steps: list[Step],
) -> list[Callable[[], dict[str, Any]]]:
    """One sequence's queries, each a function giving its row: the same queries at each length for every
    method (on the first `length` steps' maps)."""
    params = evaluation.params
    nav = params.nav
    tolerance = math.radians(nav.localization.cross_check_tolerance_deg)
    nodes = context.truth.lattice.positions
    rng = np.random.default_rng(np.random.SeedSequence(params.seed, spawn_key=(37, sequence)))
    maps = method_maps(context, steps, spec.methods, lengths)
    tasks: list[Callable[[], dict[str, Any]]] = []
    for length in lengths:
        explored = np.flatnonzero(explored_mask(nodes, steps[:length], params.explore.explored_radius_m))
        picks = {
            "explored": rng.choice(explored, size=nav.localization.samples),
            "house": rng.integers(len(nodes), size=nav.localization.samples),
        }
        queries = {
            space: [context.observe(Pose(x, y, rng.uniform(-math.pi, math.pi))) for x, y in nodes[chosen]]
            for space, chosen in picks.items()
        }
        coverages: dict[int, float] = {}  # methods sharing a map (the cross-checks) measure it once
        for method in spec.methods:
            topo = maps[(method.id, length)]
            if id(topo) not in coverages:
                coverages[id(topo)] = context.measures(topo, steps[:length])["coverage_pct"]
            known = {"method": method.id, "length": length, "house": context.name, "sequence": sequence}
            measured = {"vertices": len(topo), "coverage_pct": coverages[id(topo)]}
            checked = partial(
                localize_checked,
                topo,
                load_method(method.builder).localizer(context),
                context.rotation(seed=sequence),
                ways=method.ways,
                tolerance=tolerance,
                candidates=nav.localization.cross_check_candidates,
            )
            for space, chosen in queries.items():
                tasks += [
                    partial(
                        _query_row,
                        evaluation,
                        topo,
                        checked,
                        query,
                        ({**known, "query": number, "space": space}, measured),
                    )
                    for number, query in enumerate(chosen)
                ]
    return tasks


def _query_row(
    evaluation: Evaluation,
    topo: TopoMap,
    checked: Callable[[Observation], int],
    query: Observation,
    known: tuple[dict[str, Any], dict[str, Any]],
) -> dict[str, Any]:
    """One query's row: which query it is (`known[0]`), how far from it `checked` places it on `topo`, and the
    map's measures (`known[1]`)."""
    vertex = checked(query)
    evaluation.advance()
    return {**known[0], "error_m": topo.observations[vertex].true_pose.distance(query.true_pose), **known[1]}


def localization(evaluation: Evaluation, spec: ExperimentSpec, lengths: list[int]) -> Outcome:
    """The table (one row per method and exploration length) and its units (one per query in explored space).

    Queries are lattice nodes at random headings, drawn among the places the exploration prefix has
    explored (accuracy_pct, the paper's setting as we read it) and over the whole house
    (accuracy_house_pct); every method answers the same queries. The map's coverage of explored
    space sits beside them.
    """
    params = evaluation.params
    nav = params.nav
    evaluation.expect(
        spec.name,
        params.explore.sequences_per_house * len(lengths) * len(spec.methods) * 2 * nav.localization.samples,
        "query",
    )
    frame = pd.DataFrame(evaluation.per_house(house_queries, spec, lengths, by_sequence=True).rows)
    return Outcome(*accuracy_table(frame, nav.localization.radius_m))


def accuracy_table(frame: pd.DataFrame, radius_m: float) -> tuple[pd.DataFrame, pd.DataFrame]:
    """`localization`'s table and units from its queries (`house_queries`' rows): a query is correct when the
    chosen vertex lies within `radius_m` of it."""
    frame = frame.assign(correct=frame["error_m"] <= radius_m)
    explored, house = frame[frame["space"] == "explored"], frame[frame["space"] == "house"]
    table = (
        explored.groupby(["method", "length"], sort=False)
        .agg(
            accuracy_pct=("correct", lambda s: 100.0 * s.mean()),
            median_error_m=("error_m", "median"),
            vertices=("vertices", "mean"),
            coverage_pct=("coverage_pct", "mean"),
            queries=("correct", "size"),
        )
        .reset_index()
    )
    table["accuracy_house_pct"] = house.groupby(["method", "length"], sort=False)["correct"].mean().to_numpy() * 100
    table["radius_m"] = radius_m
    table["queries_in"] = "explored space (accuracy_pct); whole house (accuracy_house_pct)"
    units = units_frame(
        [
            {
                "method": row.method,
                "setting": row.length,
                "house": row.house,
                "unit": f"{row.sequence}/{row.query}",
                "value": 100.0 * float(row.correct),
            }
            for row in explored.itertuples()
        ]
    )
    return table, units
