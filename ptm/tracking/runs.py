"""MLflow: one run per stage, tagged with commit, profile, params hash and stage; tables, metrics, figures.

The tracking URI defaults to an absolute sqlite file (`mlflow.db` in the working directory), since MLflow
refuses the old ./mlruns file store; MLFLOW_TRACKING_URI overrides it.
"""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path
from typing import Any

import pandas as pd

from ptm.config import Params

EXPERIMENT = "ptm"


def tracking_uri() -> str:
    """MLFLOW_TRACKING_URI, or sqlite:///<cwd>/mlflow.db."""
    return os.environ.get("MLFLOW_TRACKING_URI") or f"sqlite:///{(Path.cwd() / 'mlflow.db').resolve()}"


def git_commit() -> str:
    """The checkout's commit (or 'unknown' outside git)."""
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
                              timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def metric_key(*parts: Any) -> str:
    """An MLflow-safe metric name from parts."""
    return re.sub(r"[^A-Za-z0-9_\-./ ]", "_", "/".join(str(part) for part in parts))


def log_stage(stage: str, params: Params, table: pd.DataFrame, metrics: dict[str, float],
              figures: dict[str, Any] | None = None) -> str:
    """Log one stage's table, metrics and figures as a new MLflow run; returns the run id."""
    import mlflow

    mlflow.set_tracking_uri(tracking_uri())
    mlflow.set_experiment(EXPERIMENT)
    tags = {"stage": stage, "profile": params.profile, "params_hash": params.section_hash(),
            "git_commit": git_commit(), "components": str(table["components"].iloc[0]) if "components" in table else ""}
    with mlflow.start_run(run_name=f"{stage}-{params.profile}", tags=tags) as run:
        mlflow.log_params({"profile": params.profile, "seed": params.seed,
                           **{f"memory.{k}": v for k, v in params.memory.model_dump().items()},
                           **{f"nav.{k}": v for k, v in params.nav.model_dump().items()}})
        mlflow.log_table(table, artifact_file=f"{stage}.json")
        mlflow.log_metrics({metric_key(key): float(value) for key, value in metrics.items()
                            if value is not None and value == value})
        for name, figure in (figures or {}).items():
            mlflow.log_figure(figure, name)
        return run.info.run_id
