"""`ptm bench evaluate`: seconds per experiment on the selected components, and navigation steps per second,
measured in one run on the profile's data."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from ptm.config import Params
from ptm.experiments.paper import Paper
from ptm.experiments.registry import evaluate
from ptm.experiments.spec import ExperimentSpec, NavigationSpec, experiment_names, find_experiment


def benched_experiments(folder: Path) -> list[ExperimentSpec]:
    """Every experiment of the folder but the swept ones (they repeat an evaluator and need a sweep's best.yaml)."""
    specs = [find_experiment(name, folder) for name in experiment_names(folder)]
    return [spec for spec in specs if spec.thresholds_from is None]


def bench_evaluate(
    params: Params, data_dir: Path, specs: list[ExperimentSpec], paper: Paper, workers: int = 1
) -> dict[str, Any]:
    """Time each experiment (houses over `workers` processes); navigation steps/s counts every step of the
    navigation experiments' episodes."""
    seconds, steps, navigating = {}, 0.0, 0.0
    for spec in specs:
        start = time.perf_counter()
        result = evaluate(spec, params, data_dir, paper, workers=workers)
        seconds[spec.name] = round(time.perf_counter() - start, 2)
        if isinstance(spec, NavigationSpec) and spec.summary == "success":
            steps += float((result.table["steps"] * result.table["episodes"]).sum())
            navigating += seconds[spec.name]
    return {
        "profile": params.profile,
        "components": params.components,
        "workers": workers,
        "seconds": seconds,
        "total_seconds": round(sum(seconds.values()), 2),
        "navigation_steps_per_s": round(steps / navigating, 1) if navigating else None,
    }
