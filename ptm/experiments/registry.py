"""The evaluators by name, and one entry point that runs an experiment spec on an open evaluation.

An evaluator takes (evaluation, spec, lengths) and returns an `Outcome` (table, units and the figures it
draws); the rows' `method` is the method id. `run_experiment` runs a subset of methods when asked (the
sweeps call it in-process on one open `Evaluation`), then adds labels and the paper's numbers.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ptm.config import Params
from ptm.experiments.common import Evaluation
from ptm.experiments.evaluators import load_evaluator
from ptm.experiments.paper import Paper
from ptm.experiments.result import Outcome, Result, with_labels
from ptm.experiments.spec import ExperimentSpec, resolve_lengths, with_swept_thresholds

Evaluator = Callable[[Evaluation, ExperimentSpec, list[int]], Outcome]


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
    outcome = evaluator(spec.evaluator)(evaluation, spec, lengths)
    return Result(spec, with_labels(outcome.table, spec, paper, evaluation.label_for), outcome.units, outcome.figures)


def evaluate(
    spec: ExperimentSpec, params: Params, data_dir: Path, paper: Paper, progress: bool = False, workers: int = 1
) -> Result:
    """Open the spec's houses (in `workers` processes when there are several houses), run it, close them."""
    evaluation = Evaluation(params, Path(data_dir), spec.scenes, progress=progress, workers=workers)
    try:
        return run_experiment(spec, evaluation, paper)
    finally:
        evaluation.close()
