"""Table 1: navigation success against exploration length, PTM at three theta_sparsify, SPTM, SPTM sparsified."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ptm.config import Params
from ptm.experiments.common import Evaluation, ptm_snapshots, sptm_map
from ptm.nav.episodes import run_episode

PAPER = {  # success rate (%) at exploration lengths 500 / 1000 / 2000
    "SPTM": (49.7, 64.8, 69.2),
    "SPTM p_sparsify=0.2": (3.8, 12.3, 15.4),
    "Ours theta_sparsify=0.6": (64.9, 79.1, 82.3),
    "Ours theta_sparsify=0.8": (81.8, 89.0, 91.2),
    "Ours theta_sparsify=0.9": (82.5, 92.4, 93.9),
}


def episode_rows(evaluation: Evaluation) -> pd.DataFrame:
    """Every episode of every method, house, sequence and exploration length (with the map's measures)."""
    params = evaluation.params
    lengths = list(params.explore.lengths)
    nav = params.nav
    methods_per_length = len(params.memory.sparsify_thresholds) + 2
    evaluation.expect("table1", params.explore.sequences_per_house * methods_per_length * len(lengths)
                      * nav.episodes_per_house, "episode")
    rows = []
    for context in evaluation.houses():
        episodes = evaluation.episodes(context)
        for sequence, steps in evaluation.sequences(context):
            methods = {}
            for sparsify in params.memory.sparsify_thresholds:
                for length, topo in ptm_snapshots(context, steps, params.theta.shortcut, sparsify,
                                                  lengths).items():
                    methods[(f"Ours theta_sparsify={sparsify:g}", length)] = evaluation.ptm_navigator(context, topo)
            for length in lengths:
                methods[("SPTM", length)] = evaluation.sptm_navigator(context, sptm_map(context, steps[:length], 1.0))
                keep = params.memory.sptm_keep_fraction
                methods[(f"SPTM p_sparsify={keep:g}", length)] = evaluation.sptm_navigator(
                    context, sptm_map(context, steps[:length], keep))
            for (method, length), navigator in methods.items():
                world = context.world(sequence)
                measures = context.measures(navigator.topo, steps[:length])
                for episode in episodes:
                    row = run_episode(navigator, world, context.truth, episode, nav.step_budget, nav.success_radius_m)
                    rows.append({"method": method, "length": length, "house": context.name, "sequence": sequence,
                                 "vertices": measures["vertices"], "coverage_pct": measures["coverage_pct"],
                                 "components": evaluation.label, **row})
                    evaluation.advance()
    return pd.DataFrame(rows)


def summarize(rows: pd.DataFrame) -> pd.DataFrame:
    """Mean success (%), SPL and the rest per method and length, with the paper's number beside it."""
    table = rows.groupby(["method", "length"], sort=False).agg(
        success_pct=("success", lambda s: 100.0 * s.mean()), spl=("spl", "mean"), soft_spl=("soft_spl", "mean"),
        path_length_m=("path_length_m", "mean"), steps=("steps", "mean"), replans=("replans", "mean"),
        vertices=("vertices", "mean"), coverage_pct=("coverage_pct", "mean"),
        episodes=("success", "size")).reset_index()
    lengths = sorted(rows["length"].unique())
    table["paper_success_pct"] = [
        PAPER.get(method, (None,) * 3)[lengths.index(length)] if len(lengths) == 3 else None
        for method, length in zip(table["method"], table["length"])
    ]
    for key in ("success_radius_m", "step_budget"):
        table[key] = rows[key].iloc[0]
    table["distance_type"] = rows["distance_type"].iloc[0]
    table["components"] = rows["components"].iloc[0]
    return table


def table1(params: Params, data_dir: Path, progress: bool = False) -> pd.DataFrame:
    """Table 1 as a DataFrame (one row per method and exploration length)."""
    evaluation = Evaluation(params, Path(data_dir), progress=progress)
    try:
        return summarize(episode_rows(evaluation))
    finally:
        evaluation.close()
