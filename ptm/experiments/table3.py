"""Table 3: length of the executed path relative to SPTM's, on the episodes both succeed in."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ptm.config import Params
from ptm.experiments.common import Evaluation, ptm_snapshots, sptm_map
from ptm.nav.episodes import run_episode

SHORTCUT = 0.9  # the paper's row: "Ours theta_shortcut = 0.9"
PAPER = {"SPTM": (100.0, 100.0, 100.0), f"Ours theta_shortcut={SHORTCUT:g}": (73.7, 84.6, 91.0)}


def table3(params: Params, data_dir: Path, progress: bool = False) -> pd.DataFrame:
    """Mean path length of PTM (theta_shortcut 0.9) as a percentage of SPTM's, per exploration length."""
    evaluation = Evaluation(params, Path(data_dir), progress=progress)
    lengths = list(params.explore.lengths)
    nav = params.nav
    evaluation.expect("table3", params.explore.sequences_per_house * len(lengths) * 2 * nav.episodes_per_house, "episode")
    rows = []
    ours = f"Ours theta_shortcut={SHORTCUT:g}"
    try:
        for context in evaluation.houses():
            episodes = evaluation.episodes(context)
            for sequence, steps in evaluation.sequences(context):
                snapshots = ptm_snapshots(context, steps, SHORTCUT, params.theta.sparsify, lengths)
                for length in lengths:
                    navigators = {"SPTM": evaluation.sptm_navigator(context, sptm_map(context, steps[:length], 1.0)),
                                  ours: evaluation.ptm_navigator(context, snapshots[length])}
                    for method, navigator in navigators.items():
                        world = context.world(sequence)
                        for episode in episodes:
                            row = run_episode(navigator, world, context.truth, episode, nav.step_budget,
                                              nav.success_radius_m)
                            rows.append({"method": method, "length": length, "house": context.name,
                                         "sequence": sequence, **row})
                            evaluation.advance()
    finally:
        evaluation.close()
    frame = pd.DataFrame(rows)
    key = ["length", "house", "sequence", "episode"]
    both = frame.pivot_table(index=key, columns="method", values="success", aggfunc="first").all(axis=1)
    frame = frame.join(both.rename("both_succeeded"), on=key)
    kept = frame[frame["both_succeeded"]]
    lengths_by = kept.groupby(["length", "method"])["path_length_m"].mean().unstack("method")
    table = []
    for length in lengths:
        sptm_mean = lengths_by.loc[length, "SPTM"] if length in lengths_by.index else float("nan")
        for method in ("SPTM", ours):
            mean = lengths_by.loc[length, method] if length in lengths_by.index else float("nan")
            table.append({"method": method, "length": length, "relative_path_pct": 100.0 * mean / sptm_mean,
                          "mean_path_m": mean, "episodes_both_succeeded": int((kept["length"] == length).sum() / 2),
                          "paper_relative_path_pct": PAPER[method][lengths.index(length)] if len(lengths) == 3
                          else None})
    result = pd.DataFrame(table)
    result["components"] = evaluation.label
    result["success_radius_m"] = nav.success_radius_m
    result["step_budget"] = nav.step_budget
    return result
