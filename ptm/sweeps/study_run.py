"""A sweep in MLflow: one parent run holding its trials table, best thresholds and Optuna's figures."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import optuna

from ptm.config import Params
from ptm.sweeps.run import best_trial, trials_table
from ptm.sweeps.spec import SweepSpec
from ptm.tracking.runs import stage_run


def log_sweep(sweep: SweepSpec, params: Params, run: Callable[[str], optuna.Study]) -> optuna.Study:
    """Run a sweep inside a parent MLflow run (`run(parent_run_id)` returns the study), then log its trials
    table, best thresholds and Optuna's figures to that run."""
    import mlflow

    with stage_run(
        f"sweep@{sweep.name}",
        params,
        params.components,
        extra_params={"sweep.spec": json.dumps(sweep.model_dump(mode="json"))},
    ) as parent:
        study = run(parent.info.run_id)
        table = trials_table(study)
        mlflow.log_text(table.to_csv(index=False), f"sweeps/{sweep.name}-trials.csv")
        best = best_trial(study, sweep)
        mlflow.log_dict(
            {"trial": best.number, "thresholds": best.params, "values": best.values, "study": study.study_name},
            "best.json",
        )
        mlflow.log_metrics(
            {f"best.{objective.metric}": value for objective, value in zip(sweep.objectives, best.values)}
        )
        for name, figure in sweep_figures(study, sweep).items():
            mlflow.log_figure(figure, f"figures/{name}")
        return study


def sweep_figures(study: optuna.Study, sweep: SweepSpec) -> dict[str, Any]:
    """Optimisation history and parameter importances (single objective), or the Pareto front (two)."""
    import matplotlib

    matplotlib.use("Agg")
    from optuna.visualization import matplotlib as plots

    complete = [trial for trial in study.trials if trial.state.name == "COMPLETE"]
    if len(complete) < 2:
        return {}
    if len(sweep.objectives) == 2:
        names: list[str] = [objective.metric for objective in sweep.objectives]
        return {"pareto_front.png": plots.plot_pareto_front(study, target_names=names).figure}
    figures = {"optimization_history.png": plots.plot_optimization_history(study).figure}
    if len(sweep.search.ranges()) > 1:
        figures["param_importances.png"] = plots.plot_param_importances(study).figure
    return figures
