"""`ptm evaluate c_vision`: does C use its images? `ptm.experiments.control_probes` as an experiment.

Each method id names a probe (`c`, `nohint_c_random_target`, `nohint_c_frozen_view`, `sptm_c...`, `blind`, `expert`,
`teacher`, `random`); every probe drives the same pairs of the spec's houses, and a row gives its success
per goal distance with the share reached when the target lay ahead of the start and behind it, and the
share of its steps that met an obstacle (`collisions_per_step`). With
`components: oracle` only the baselines run (the network probes need trained networks). Units: one per
pair, so the report's intervals resample pairs within houses.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ptm.errors import InputError
from ptm.experiments.common import Evaluation
from ptm.experiments.control_probes import BASELINES, DISTANCES_M, TOLERANCE_M, probe_outcomes, probe_units
from ptm.experiments.result import Outcome, units_frame
from ptm.experiments.spec import VisionSpec


def vision(evaluation: Evaluation, spec: VisionSpec, lengths: list[int]) -> Outcome:
    """Success per probe and goal distance, with the pair counts and the split by target ahead or behind."""
    params = evaluation.params
    if list(spec.distances_m) != list(DISTANCES_M) or spec.tolerance_m != TOLERANCE_M:
        raise InputError(
            f"{spec.name}: distances_m {spec.distances_m} +- {spec.tolerance_m}: the probes run "
            f"Table 5's {list(DISTANCES_M)} +- {TOLERANCE_M}"
        )
    probes = tuple(method.id for method in spec.methods if params.components == "learned" or method.id in BASELINES)
    per_distance = max(1, params.training.table5_pairs_per_house // len(DISTANCES_M))
    outcomes = probe_outcomes(params, evaluation.data_dir, evaluation.names, probes, per_distance, evaluation.workers)
    distances = np.array([pair.distance_m for pair in outcomes.pairs])
    rows, units = [], []
    for probe, run in outcomes.runs.items():
        reached = run.reached
        for centre in DISTANCES_M:
            chosen = distances == centre
            ahead, behind = chosen & outcomes.ahead, chosen & ~outcomes.ahead
            rows.append(
                {
                    "method": probe,
                    "distance_m": centre,
                    "success_pct": 100.0 * reached[chosen].mean(),
                    "pairs": int(chosen.sum()),
                    "ahead_pct": 100.0 * reached[ahead].mean() if ahead.any() else None,
                    "behind_pct": 100.0 * reached[behind].mean() if behind.any() else None,
                    "collisions_per_step": run.collisions_per_step(chosen),
                    "tolerance_m": spec.tolerance_m,
                    "budget_steps": params.training.c.budget_steps,
                }
            )
        units += probe_units(outcomes, probe)
    return Outcome(pd.DataFrame(rows), units_frame(units))
