"""The evaluators by name, and one entry point that runs an experiment spec on an open evaluation.

An evaluator takes (evaluation, spec, lengths) and returns (table, units); the rows' `method` is the
method id. `run_experiment` runs a subset of methods when asked (the sweeps call it in-process on one
open `Evaluation`), then adds labels, the paper's numbers and the pictures.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pandas as pd

from ptm.config import Params
from ptm.experiments.common import Evaluation
from ptm.experiments.evaluators import load_evaluator
from ptm.experiments.paper import Paper
from ptm.experiments.result import Result, with_labels
from ptm.experiments.spec import ExperimentSpec, resolve_lengths, with_swept_thresholds

Evaluator = Callable[[Evaluation, ExperimentSpec, list[int]], tuple[pd.DataFrame, pd.DataFrame]]


def evaluator(kind: str) -> Evaluator:
    """The function behind an evaluator name (`ptm.experiments.evaluators`)."""
    return load_evaluator(kind)


def run_experiment(
    spec: ExperimentSpec, evaluation: Evaluation, paper: Paper, methods: list[str] | None = None
) -> Result:
    """Run `spec` (or only the named methods of it) on an open evaluation."""
    spec = with_swept_thresholds(spec)
    if methods is not None:
        spec = spec.model_copy(update={"methods": [spec.method(method) for method in methods]})
    lengths = resolve_lengths(spec.lengths, evaluation.params.explore.lengths)
    evaluation.figures = {}
    table, units = evaluator(spec.evaluator)(evaluation, spec, lengths)
    table = with_labels(table, spec, paper, evaluation.label_for)
    figures = dict(evaluation.figures)
    if spec.evaluator == "map_size":
        figures[f"{spec.name}.png"] = map_size_figure(table, spec)
    return Result(spec, table, units, figures)


def evaluate(
    spec: ExperimentSpec, params: Params, data_dir: Path, paper: Paper, progress: bool = False, workers: int = 1
) -> Result:
    """Open the spec's houses (in `workers` processes when there are several houses), run it, close them."""
    evaluation = Evaluation(params, Path(data_dir), spec.scenes, progress=progress, workers=workers)
    try:
        return run_experiment(spec, evaluation, paper)
    finally:
        evaluation.close()


def map_size_figure(table: pd.DataFrame, spec: ExperimentSpec) -> Any:
    """Figure 5: vertices (log scale, +-1 std) and coverage against exploration length, one line per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (axes, cover) = plt.subplots(1, 2, figsize=(11, 4), dpi=110)
    for label, rows in table.groupby("label", sort=False):
        (line,) = axes.plot(rows["length"], rows["vertices_mean"], marker="o", markersize=3, label=label)
        if rows["vertices_std"].notna().any():
            axes.fill_between(
                rows["length"],
                rows["vertices_mean"] - rows["vertices_std"].fillna(0),
                rows["vertices_mean"] + rows["vertices_std"].fillna(0),
                alpha=0.2,
            )
        cover.plot(rows["length"], rows["coverage_pct"], marker="o", markersize=3, color=line.get_color(), label=label)
    axes.set_xlabel("exploration length (steps)")
    axes.set_ylabel("vertices in memory")
    axes.set_yscale("log")
    axes.set_title(spec.title)
    axes.legend(fontsize=8)
    cover.set_xlabel("exploration length (steps)")
    cover.set_ylabel("coverage (%)")
    cover.set_title("explored places with a vertex within the localization radius")
    figure.suptitle(f"{table['components'].iloc[0]}; elimination: {table['elimination'].iloc[0]}", fontsize=9)
    figure.tight_layout(rect=(0, 0, 1, 0.95))
    return figure
