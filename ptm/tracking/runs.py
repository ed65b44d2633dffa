"""MLflow: one run per stage, tagged with commit, profile, params hash, stage and components; tables, metrics
(curves with step), units and figures.

The tracking URI defaults to an absolute sqlite file (`mlflow.db` in the working directory), since MLflow
refuses the old ./mlruns file store; MLFLOW_TRACKING_URI overrides it.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import pandas as pd

from ptm.config import Params
from ptm.experiments.result import Result, setting_label
from ptm.tracking.store import ensure_store

EXPERIMENT = "ptm"


def tracking_uri() -> str:
    """MLFLOW_TRACKING_URI, or sqlite:///<cwd>/mlflow.db; a sqlite store is created first if missing (`ensure_store`)."""
    return ensure_store(os.environ.get("MLFLOW_TRACKING_URI") or f"sqlite:///{(Path.cwd() / 'mlflow.db').resolve()}")


def git_commit() -> str:
    """The checkout's commit (or 'unknown' outside git)."""
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
                              timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def run_tags(stage: str, params: Params, components: str) -> dict[str, str]:
    """The tags every run of the project carries."""
    return {"stage": stage, "profile": params.profile, "params_hash": params.section_hash(), "git_commit": git_commit(),
            "components": components}


def flat_params(params: Params) -> dict[str, Any]:
    """Every parameter of the resolved profile as `section.key` (lists as their JSON text)."""
    out: dict[str, Any] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for key, inner in value.items():
                walk(f"{prefix}.{key}" if prefix else str(key), inner)
        else:
            out[prefix] = json.dumps(value) if isinstance(value, (list, tuple)) else value
    walk("", params.model_dump(mode="json"))
    return out


@contextmanager
def stage_run(stage: str, params: Params, components: str, extra_tags: dict[str, str] | None = None,
              extra_params: dict[str, Any] | None = None) -> Iterator[Any]:
    """An MLflow run `<stage>-<profile>` in the project's experiment, tagged (`run_tags`) and with every
    parameter logged flat; yields the active run."""
    import mlflow

    mlflow.set_tracking_uri(tracking_uri())
    mlflow.set_experiment(EXPERIMENT)
    tags = {**run_tags(stage, params, components), **(extra_tags or {})}
    with mlflow.start_run(run_name=f"{stage.replace('@', '-')}-{params.profile}", tags=tags) as run:
        mlflow.log_params({**flat_params(params), **(extra_params or {})})
        yield run


def result_metrics(result: Result) -> list[tuple[str, float, int]]:
    """(key, value, step) for every numeric cell: `<experiment>.<method id>.<column>`, with step = exploration
    length where the experiment varies it, else the setting in the key (`...connected_pct.r_m_0.2`)."""
    spec, table = result.spec, result.table
    columns = [column for column in table.columns if column not in ("method", spec.key)
               and pd.api.types.is_numeric_dtype(table[column]) and not column.startswith("paper_")]
    out = []
    for row in table.to_dict("records"):
        setting = row[spec.key]
        for column in columns:
            value = row[column]
            if value is None or value != value:
                continue
            key = f"{spec.name}.{row['method']}.{column}"
            if spec.key == "length":
                out.append((key, float(value), int(setting)))
            else:
                out.append((f"{key}.{spec.key}_{setting_label(setting)}", float(value), 0))
    return out


def log_summary(stage: str, params: Params, summary: dict[str, Any], artifacts: tuple[Path, ...] = ()) -> str:
    """One MLflow run for a data or report stage: tags, flat params, its numeric summary as metrics, the
    whole summary as `summary.json` and any files; returns the run id."""
    import mlflow

    with stage_run(stage, params, params.components) as run:
        mlflow.log_metrics({key: float(value) for key, value in summary.items()
                            if isinstance(value, (int, float)) and not isinstance(value, bool) and value == value})
        mlflow.log_dict(summary, "summary.json")
        for path in artifacts:
            mlflow.log_artifact(str(path))
        return run.info.run_id


def log_result(result: Result, params: Params) -> str:
    """One MLflow run for an evaluation: tags, flat params, metrics (curves with step), the table (log_table
    and CSV), its units, the spec and every figure; returns the run id."""
    import mlflow
    from mlflow.entities import Metric

    spec = result.spec
    tags = {"experiment": spec.name, "evaluator": spec.evaluator, "components_kind": params.components}
    with stage_run(f"evaluate@{spec.name}", params, str(result.table["components"].iloc[0]), tags) as run:
        stamp = int(time.time() * 1000)
        metrics = [Metric(key, value, stamp, step) for key, value, step in result_metrics(result)]
        client = mlflow.tracking.MlflowClient()
        for start in range(0, len(metrics), 500):
            client.log_batch(run.info.run_id, metrics=metrics[start:start + 500])
        mlflow.log_table(result.table, artifact_file=f"tables/{spec.name}.json")
        mlflow.log_text(result.table.to_csv(index=False), f"tables/{spec.name}.csv")
        mlflow.log_text(result.units.to_csv(index=False), f"units/{spec.name}.csv")
        mlflow.log_dict(spec.model_dump(mode="json"), f"spec/{spec.name}.json")
        for name, figure in result.figures.items():
            mlflow.log_figure(figure, f"figures/{name}")
        return run.info.run_id
