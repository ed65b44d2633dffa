"""MLflow: one run per stage, tagged with commit, profile, params hash, stage and components, with every
parameter logged flat; a data or report stage's summary as metrics (an evaluation's run:
`ptm.experiments.result_run`, a sweep's: `ptm.sweeps.study_run`).

The tracking URI defaults to an absolute sqlite file (`mlflow.db` in the working directory), since MLflow
refuses the old ./mlruns file store; MLFLOW_TRACKING_URI overrides it.
"""

from __future__ import annotations

import json
import os
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ptm.config import Params, dotted_leaves
from ptm.tracking.store import ensure_store

if TYPE_CHECKING:
    from mlflow import ActiveRun

EXPERIMENT = "ptm"


def tracking_uri() -> str:
    """MLFLOW_TRACKING_URI, or sqlite:///<cwd>/mlflow.db; a sqlite store is created first if missing (`ensure_store`)."""
    return ensure_store(os.environ.get("MLFLOW_TRACKING_URI") or f"sqlite:///{(Path.cwd() / 'mlflow.db').resolve()}")


@contextmanager
def tracking_at(uri: str | None) -> Iterator[None]:
    """MLFLOW_TRACKING_URI set to `uri` for the block (None: left as it is), then back to what it was."""
    saved = os.environ.get("MLFLOW_TRACKING_URI")
    if uri:
        os.environ["MLFLOW_TRACKING_URI"] = uri
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop("MLFLOW_TRACKING_URI", None)
        else:
            os.environ["MLFLOW_TRACKING_URI"] = saved


def git_commit() -> str:
    """The checkout's commit (or 'unknown' outside git)."""
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def run_tags(stage: str, params: Params, components: str) -> dict[str, str]:
    """The tags every run of the project carries."""
    return {
        "stage": stage,
        "profile": params.profile,
        "params_hash": params.section_hash(),
        "git_commit": git_commit(),
        "components": components,
    }


def flat_params(params: Params) -> dict[str, Any]:
    """Every parameter of the resolved profile as `section.key` (lists as their JSON text)."""
    leaves = dotted_leaves(params.model_dump(mode="json"))
    return {key: json.dumps(value) if isinstance(value, (list, tuple)) else value for key, value in leaves.items()}


@contextmanager
def stage_run(
    stage: str,
    params: Params,
    components: str,
    extra_tags: dict[str, str] | None = None,
    extra_params: dict[str, Any] | None = None,
) -> Iterator[ActiveRun]:
    """An MLflow run `<stage>-<profile>` in the project's experiment, tagged (`run_tags`) and with every
    parameter logged flat; yields the active run."""
    import mlflow

    mlflow.set_tracking_uri(tracking_uri())
    mlflow.set_experiment(EXPERIMENT)
    tags = {**run_tags(stage, params, components), **(extra_tags or {})}
    with mlflow.start_run(run_name=f"{stage.replace('@', '-')}-{params.profile}", tags=tags) as run:
        mlflow.log_params({**flat_params(params), **(extra_params or {})})
        yield run


def log_summary(stage: str, params: Params, summary: dict[str, Any], artifacts: tuple[Path, ...] = ()) -> str:
    """One MLflow run for a data or report stage: tags, flat params, its numeric summary as metrics, the
    whole summary as `summary.json` and any files; returns the run id."""
    import mlflow

    with stage_run(stage, params, params.components) as run:
        mlflow.log_metrics(
            {
                key: float(value)
                for key, value in summary.items()
                if isinstance(value, (int, float)) and not isinstance(value, bool) and value == value
            }
        )
        mlflow.log_dict(summary, "summary.json")
        for path in artifacts:
            mlflow.log_artifact(str(path))
        return run.info.run_id
