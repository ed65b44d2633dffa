"""Table 5: the local controller with and without the pose hint delta p (section 5.5).

Start and target are frames of the test houses' exploration sequences whose straight distance lies
within 0.2 m of 0.5, 1, 3 or 5 m (and at most `oracle.calibration_max_gap_steps` steps apart); the
hint is the noisy odometry composed between them. Success: within `nav.success_radius_m` of the target
in `training.c_budget_steps` steps (paper: 0.5 m in 30 steps, 2,000 pairs per test house; here
`training.table5_pairs_per_house`, spread evenly over the four distances).
"""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np
import pandas as pd

from ptm.config import Params
from ptm.data.observations import load_sequence
from ptm.experiments.common import Evaluation
from ptm.models.calibration import odometry_between, rollout
from ptm.models.components import PoseHint
from ptm.sim.geometry import Pose

DISTANCES_M = (0.5, 1.0, 3.0, 5.0)
TOLERANCE_M = 0.2
PAPER = {"C": (97.9, 95.2, 82.8, 44.9), "C w/o delta p": (98.0, 93.5, 42.0, 23.1)}
ATTEMPTS = 50  # starts tried per pair before a distance is given up in a sequence


def distance_pairs(rows: pd.DataFrame, count: int, centre: float, max_gap: int,
                   rng: np.random.Generator) -> list[tuple[int, int]]:
    """Up to `count` (start, target) steps of a sequence whose straight distance is centre +- 0.2 m."""
    xy = rows[["x", "y"]].to_numpy()
    pairs: list[tuple[int, int]] = []
    for _ in range(count * ATTEMPTS):
        if len(pairs) == count:
            break
        start = int(rng.integers(len(xy)))
        lo, hi = max(0, start - max_gap), min(len(xy), start + max_gap + 1)
        gaps = np.abs(np.hypot(*(xy[lo:hi] - xy[start]).T) - centre)
        choices = np.flatnonzero(gaps <= TOLERANCE_M)
        if len(choices):
            pairs.append((start, lo + int(rng.choice(choices))))
    return pairs


def table5(params: Params, data_dir: Path, progress: bool = False) -> pd.DataFrame:
    """Table 5 as a DataFrame: success per controller and goal distance, with the pair counts."""
    evaluation = Evaluation(params, Path(data_dir), progress=progress)
    per_distance = max(1, params.training.table5_pairs_per_house // len(DISTANCES_M))
    evaluation.expect("table5", 2 * per_distance * len(DISTANCES_M), "rollout")
    rows = []
    try:
        for context in evaluation.houses():
            controllers = {"C": (context.controller(), True),
                           "C w/o delta p": (context.components.controller(context, hint=False), False)}
            rng = np.random.default_rng(np.random.SeedSequence(params.seed, spawn_key=(47, zlib.crc32(context.name.encode()))))
            sequences = params.explore.sequences_per_house
            for centre in DISTANCES_M:
                for sequence in range(sequences):
                    frame = load_sequence(context.explore_dir, context.name, sequence)
                    count = len(range(sequence, per_distance, sequences))
                    pairs = distance_pairs(frame, count, centre, params.oracle.calibration_max_gap_steps, rng)
                    for number, (start, end) in enumerate(pairs):
                        here, there = (Pose(*frame.loc[index, ["x", "y", "theta"]].to_numpy()) for index in (start, end))
                        for method, (controller, with_hint) in controllers.items():
                            hint = PoseHint.towards(odometry_between(frame, start, end)) if with_hint else None
                            reached, steps = rollout(context, controller, here, there, hint,
                                                     params.training.c_budget_steps, params.nav.success_radius_m,
                                                     seed=number)
                            rows.append({"method": method, "distance_m": centre, "house": context.name,
                                         "sequence": sequence, "straight_m": here.distance(there),
                                         "reached": reached, "steps": steps})
                            evaluation.advance()
    finally:
        evaluation.close()
    frame = pd.DataFrame(rows)
    table = frame.groupby(["method", "distance_m"], sort=False).agg(
        success_pct=("reached", lambda s: 100.0 * s.mean()), pairs=("reached", "size"),
        mean_steps=("steps", "mean")).reset_index()
    table["paper_success_pct"] = [PAPER[method][DISTANCES_M.index(distance)]
                                  for method, distance in zip(table["method"], table["distance_m"])]
    table["tolerance_m"] = TOLERANCE_M
    table["budget_steps"] = params.training.c_budget_steps
    table["components"] = evaluation.label
    return table
