"""What the report knows, read from MLflow alone: the latest evaluation run of each experiment per components,
its table, units, spec and figures (artifacts), its curves (metric history), the training runs and the sweeps."""

from __future__ import annotations

import io
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from ptm.errors import InputError
from ptm.tracking.models import ModelVersion, versions_by_digest
from ptm.tracking.runs import EXPERIMENT, tracking_uri
from ptm.tracking.store import ensure_store

if TYPE_CHECKING:
    from mlflow.entities import Run
    from mlflow.tracking import MlflowClient

LOSS_METRICS = ("train_loss_step", "train_loss")


@dataclass
class EvaluationRun:
    """One `evaluate@<experiment>` run as the report uses it."""

    experiment: str
    components: str
    run_id: str
    tags: dict[str, str]
    params: dict[str, str]
    spec: dict[str, Any]
    table: pd.DataFrame
    units: pd.DataFrame
    figures: dict[str, bytes] = field(default_factory=dict)
    models: dict[str, ModelVersion] = field(default_factory=dict)  # the registered versions of the weights it loaded


@dataclass
class TrainingRun:
    """One `train@<network>` run: its loss curve (step, value) and its tags."""

    network: str
    run_id: str
    metric: str
    curve: list[tuple[int, float]]
    tags: dict[str, str]


@dataclass
class SweepRun:
    """A sweep's parent run: its spec, best trial, trials table and Optuna's figures."""

    name: str
    run_id: str
    spec: dict[str, Any]
    best: dict[str, Any]
    trials: pd.DataFrame
    figures: dict[str, bytes]


@dataclass
class Record:
    """Everything the report reads."""

    uri: str
    evaluations: list[EvaluationRun]
    training: list[TrainingRun]
    sweeps: list[SweepRun] = field(default_factory=list)

    def runs_of(self, experiment: str) -> list[EvaluationRun]:
        """The experiment's runs, oracle components first."""
        return sorted(
            (run for run in self.evaluations if run.experiment == experiment),
            key=lambda run: (run.tags.get("components_kind") != "oracle", run.components),
        )


def _text(client: MlflowClient, run_id: str, path: str) -> str:
    with tempfile.TemporaryDirectory() as folder:
        return Path(client.download_artifacts(run_id, path, folder)).read_text()


def _figures(client: MlflowClient, run_id: str) -> dict[str, bytes]:
    out = {}
    with tempfile.TemporaryDirectory() as folder:
        for entry in client.list_artifacts(run_id, "figures"):
            out[Path(entry.path).name] = Path(client.download_artifacts(run_id, entry.path, folder)).read_bytes()
    return out


def _evaluation_run(client: MlflowClient, run: Run) -> EvaluationRun:
    """An evaluation's run, read back: its tags, params, spec, table, units, figures and model versions."""
    tags, run_id = run.data.tags, run.info.run_id
    name = tags["stage"].split("@", 1)[1]
    return EvaluationRun(
        name,
        tags.get("components", ""),
        run_id,
        dict(tags),
        dict(run.data.params),
        json.loads(_text(client, run_id, f"spec/{name}.json")),
        pd.read_csv(io.StringIO(_text(client, run_id, f"tables/{name}.csv"))),
        pd.read_csv(io.StringIO(_text(client, run_id, f"units/{name}.csv")), dtype={"unit": str}),
        _figures(client, run_id),
        versions_by_digest(client, tags),
    )


def _sweep_run(client: MlflowClient, run: Run) -> SweepRun:
    """A study's parent run, read back: its spec, best trial, trials and figures."""
    run_id = run.info.run_id
    name = run.data.tags["stage"].split("@", 1)[1]
    return SweepRun(
        name,
        run_id,
        json.loads(run.data.params.get("sweep.spec", "{}")),
        json.loads(_text(client, run_id, "best.json")),
        pd.read_csv(io.StringIO(_text(client, run_id, f"sweeps/{name}-trials.csv"))),
        _figures(client, run_id),
    )


def _training_run(client: MlflowClient, run: Run) -> TrainingRun:
    """A training's run, read back: its loss curve (the first of `LOSS_METRICS` it logged) and tags."""
    metric = next((name for name in LOSS_METRICS if name in run.data.metrics), None)
    curve = (
        [(point.step, point.value) for point in client.get_metric_history(run.info.run_id, metric)] if metric else []
    )
    stage = run.data.tags["stage"]
    return TrainingRun(stage.split("@", 1)[1], run.info.run_id, metric or "", sorted(curve), dict(run.data.tags))


def collect(profile: str, uri: str | None = None) -> Record:
    """The latest run of every evaluation (per experiment and components) and training stage of `profile`."""
    from mlflow.tracking import MlflowClient

    uri = ensure_store(uri) if uri else tracking_uri()
    os.environ.setdefault("MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR", "false")
    client = MlflowClient(tracking_uri=uri)
    experiment = client.get_experiment_by_name(EXPERIMENT)
    if experiment is None:
        raise InputError(f"{uri}: no MLflow experiment {EXPERIMENT!r} (run `dvc repro` or `ptm evaluate` first)")
    runs = client.search_runs(
        [experiment.experiment_id],
        filter_string=f"tags.profile = '{profile}'",
        order_by=["attributes.start_time DESC"],
        max_results=5000,
    )
    evaluations, training, sweeps = [], [], []
    seen: set[tuple[str, str | None] | str] = set()  # (stage, components) of evaluations, stages of the others
    for run in runs:
        tags, stage = run.data.tags, run.data.tags.get("stage", "")
        if run.info.status != "FINISHED":
            continue
        if stage.startswith("evaluate@"):
            key = (stage, tags.get("components"))
            if key not in seen:
                seen.add(key)
                evaluations.append(_evaluation_run(client, run))
        elif stage.startswith("sweep@") and "mlflow.parentRunId" not in tags and stage not in seen:
            seen.add(stage)
            sweeps.append(_sweep_run(client, run))
        elif stage.startswith("train@") and stage not in seen:
            seen.add(stage)
            training.append(_training_run(client, run))
    if not evaluations:
        raise InputError(f"{uri}: no finished evaluation runs for profile {profile!r} (run `dvc repro` first)")
    return Record(uri, evaluations, sorted(training, key=lambda run: run.network), sweeps)


def metric_curve(uri: str, run_id: str, key: str) -> list[tuple[int, float]]:
    """A metric's history as (step, value), by step."""
    from mlflow.tracking import MlflowClient

    return sorted((point.step, point.value) for point in MlflowClient(tracking_uri=uri).get_metric_history(run_id, key))
