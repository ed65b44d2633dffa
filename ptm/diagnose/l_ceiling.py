"""How well could any L predict the trained C? C rolled out again and again on L's test-house pairs.

L's labels are C's outcomes, and C acts by sampling (`training.c.actions`) under motion noise, so the
same pair can succeed once and fail the next time. This diagnostic runs C `repeats` times on the pairs
`ptm train l` scores L on (run k under seed `seed + k`, so run 0 is the one in L's summary) and
predicts each run's outcomes by the mean of the other runs: that leave-one-out ROC AUC is what an L
that knew C's chance on every pair would come near; L's own AUC on the same runs stands beside it.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.metrics import roc_auc_score

from ptm.config import Params
from ptm.errors import InputError
from ptm.learn.held_out import reachability_scores
from ptm.learn.modules import PairModule
from ptm.learn.store import load_weights, weights_path
from ptm.learn.train_reach import TestHousePairs


def _auc_per_run(outcomes: np.ndarray, score_of: Callable[[int], np.ndarray]) -> list[float | None]:
    """ROC AUC of each run's outcomes against `score_of(run)` (None for a run whose pairs all agree)."""
    return [
        float(roc_auc_score(outcomes[k], score_of(k))) if 0 < outcomes[k].mean() < 1 else None
        for k in range(len(outcomes))
    ]


def _mean(values: list[float | None]) -> float | None:
    known = [value for value in values if value is not None]
    return float(np.mean(known)) if known else None


def outcome_ceiling(params: Params, data_dir: Path, repeats: int = 6) -> dict[str, Any]:
    """Per test-house pair set: how often C's runs disagree, the leave-one-out AUC and L's AUC per run."""
    if repeats < 2:
        raise InputError(f"repeats {repeats}: expected at least 2 (each run is predicted by the others)")
    test = TestHousePairs.open(params, data_dir)
    l_module = load_weights(weights_path(data_dir, "l"), "l", PairModule)
    tables = [house.table for house in test.houses]
    out: dict[str, Any] = {"repeats": repeats, "seeds": [params.seed + k for k in range(repeats)]}
    for name in test.pair_sets:
        runs = [
            test.roll_out(
                params.model_copy(update={"seed": params.seed + k}), name, f"C on {name}, run {k + 1} of {repeats}"
            )
            for k in range(repeats)
        ]
        outcomes = np.stack([run["reached"].to_numpy().astype(bool) for run in runs])
        scores = reachability_scores(l_module, runs[0], tables)  # the same pairs (and panoramas) in every run
        totals = outcomes.sum(axis=0)  # successes per pair over all runs, summed once

        def others_share(k: int, totals: np.ndarray = totals, outcomes: np.ndarray = outcomes) -> np.ndarray:
            return (totals - outcomes[k]) / (repeats - 1)

        def l_scores(k: int, scores: np.ndarray = scores) -> np.ndarray:
            return scores

        leave_one_out = _auc_per_run(outcomes, others_share)
        by_l = _auc_per_run(outcomes, l_scores)
        out[name] = {
            "pairs": int(outcomes.shape[1]),
            "positive_fraction": float(outcomes.mean()),
            "mixed_outcome_fraction": float((outcomes.any(axis=0) & ~outcomes.all(axis=0)).mean()),
            "leave_one_out_auc": _mean(leave_one_out),
            "l_auc": _mean(by_l),
            "leave_one_out_auc_per_run": leave_one_out,
            "l_auc_per_run": by_l,
        }
    return out
