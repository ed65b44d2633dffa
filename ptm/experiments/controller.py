"""Controller experiments (Table 5): the local controller with and without the pose hint delta p (section 5.5).

Start and target are frames of the test houses' exploration sequences whose straight distance lies
within the spec's tolerance of each of its distances (paper: 0.2 m of 0.5, 1, 3 or 5 m), at most
`oracle.calibration_max_gap_steps` steps apart, the target after the start (`target_order: later`, the
way the sequence travelled: our reading of "points randomly sampled on exploration trajectories"); the
hint is the noisy odometry composed between them. Success: within `nav.success_radius_m` of the target
in `training.c.budget_steps` steps (paper: 0.5 m in 30 steps, 2,000 pairs per test house; here
`training.table5_pairs_per_house`, spread evenly over the four distances). A method with `visual_fix`
drives without delta p on what C's visual fix places (`ptm.models.sighted`); where the selected C has no fix
(the local oracle C places a target it sees by itself, or `nav.fix.enabled` is off) it is C w/o delta p.
"""

from __future__ import annotations

import zlib

import numpy as np
import pandas as pd

from ptm.data.observations import load_sequence
from ptm.data.track import Track, distance_pairs
from ptm.experiments.calibrate import rollout
from ptm.experiments.common import Evaluation
from ptm.experiments.context import HouseContext
from ptm.experiments.result import Outcome, units_frame
from ptm.experiments.spec import ControllerSpec, MethodSpec
from ptm.models.components import Controller, PoseHint
from ptm.models.sighted import FixPlacer, SightedController


def method_controller(context: HouseContext, method: MethodSpec) -> Controller:
    """The controller a Table 5 method names: C with or without delta p, or C placing its target by its fix."""
    fix = context.fix() if method.visual_fix else None
    if fix is None:
        return context.controller(hint=method.hint)
    placer = FixPlacer(context.reach(), fix, context.fix_threshold)
    return SightedController(context.controller(), context.controller(hint=False), placer)


def house_rollouts(
    evaluation: Evaluation, context: HouseContext, spec: ControllerSpec, per_distance: int
) -> list[dict]:
    """One house's rollouts: every controller from the same starts to the same targets."""
    params, distances = evaluation.params, spec.distances_m
    rows = []
    controllers = {method.id: (method_controller(context, method), method.hint) for method in spec.methods}
    rng = np.random.default_rng(np.random.SeedSequence(params.seed, spawn_key=(47, zlib.crc32(context.name.encode()))))
    sequences = params.explore.sequences_per_house
    for centre in distances:
        for sequence in range(sequences):
            track = Track.of(load_sequence(context.explore_dir, context.name, sequence))
            count = len(range(sequence, per_distance, sequences))
            pairs = distance_pairs(
                track,
                count,
                centre,
                spec.tolerance_m,
                params.oracle.calibration_max_gap_steps,
                rng,
                later=spec.target_order == "later",
            )
            for number, (start, end) in enumerate(pairs):
                here, there = track.pose(start), track.pose(end)
                for method, (policy, with_hint) in controllers.items():
                    hint = PoseHint.towards(track.odometry_between(start, end)) if with_hint else None
                    reached, steps = rollout(
                        context,
                        policy,
                        here,
                        there,
                        hint,
                        params.training.c.budget_steps,
                        params.nav.success_radius_m,
                        seed=number,
                    )
                    rows.append(
                        {
                            "method": method,
                            "distance_m": centre,
                            "house": context.name,
                            "sequence": sequence,
                            "pair": number,
                            "straight_m": here.distance(there),
                            "reached": reached,
                            "steps": steps,
                        }
                    )
                    evaluation.advance()
    return rows


def controller(evaluation: Evaluation, spec: ControllerSpec, lengths: list[int]) -> Outcome:
    """Success per controller and goal distance, with the pair counts; units: one per rollout."""
    params = evaluation.params
    distances = spec.distances_m
    per_distance = max(1, params.training.table5_pairs_per_house // len(distances))
    evaluation.expect(spec.name, len(spec.methods) * per_distance * len(distances), "rollout")
    frame = pd.DataFrame(evaluation.per_house(house_rollouts, spec, per_distance).rows)
    table = (
        frame.groupby(["method", "distance_m"], sort=False)
        .agg(
            success_pct=("reached", lambda s: 100.0 * s.mean()), pairs=("reached", "size"), mean_steps=("steps", "mean")
        )
        .reset_index()
    )
    table["tolerance_m"] = spec.tolerance_m
    table["budget_steps"] = params.training.c.budget_steps
    units = units_frame(
        [
            {
                "method": row.method,
                "setting": row.distance_m,
                "house": row.house,
                "unit": f"{row.sequence}/{row.pair}",
                "value": 100.0 * float(row.reached),
            }
            for row in frame.itertuples()
        ]
    )
    return Outcome(table, units)
