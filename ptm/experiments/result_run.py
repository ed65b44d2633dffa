"""An evaluation in MLflow: one run per experiment with its metrics (curves by exploration length), table,
units, spec and figures (`ptm.tracking.runs` gives the run, its tags and params)."""

from __future__ import annotations

import time
from pathlib import Path

import pandas as pd

from ptm.config import Params
from ptm.experiments.factory import NETWORKS
from ptm.experiments.result import Result, setting_label
from ptm.io import sha256_file
from ptm.learn.store import weights_path
from ptm.tracking.models import weights_tags
from ptm.tracking.runs import stage_run


def result_metrics(result: Result) -> list[tuple[str, float, int]]:
    """(key, value, step) for every numeric cell: `<experiment>.<method id>.<column>`, with step = exploration
    length where the experiment varies it, else the setting in the key (`...connected_pct.r_m_0.2`)."""
    spec, table = result.spec, result.table
    columns = [
        column
        for column in table.columns
        if column not in ("method", spec.key)
        and pd.api.types.is_numeric_dtype(table[column])
        and not column.startswith("paper_")
    ]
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


def loaded_weights(params: Params, data_dir: Path) -> dict[str, str]:
    """sha256 of each network's weights an evaluation with learned components loads (none for the oracles)."""
    if params.components != "learned":
        return {}
    paths = {network: weights_path(data_dir, network) for network in ("encoder", *NETWORKS)}
    return {network: sha256_file(path) for network, path in paths.items() if path.is_file()}


def log_result(result: Result, params: Params, data_dir: Path) -> str:
    """One MLflow run for an evaluation: tags (with the digests of the weights it loaded, which name their
    registered model versions), flat params, metrics (curves with step), the table (log_table and CSV), its
    units, the spec and every figure; returns the run id."""
    import mlflow
    from mlflow.entities import Metric

    spec = result.spec
    tags = {
        "experiment": spec.name,
        "evaluator": spec.evaluator,
        "components_kind": params.components,
        **weights_tags(loaded_weights(params, data_dir)),
    }
    with stage_run(f"evaluate@{spec.name}", params, str(result.table["components"].iloc[0]), tags) as run:
        stamp = int(time.time() * 1000)
        metrics = [Metric(key, value, stamp, step) for key, value, step in result_metrics(result)]
        client = mlflow.tracking.MlflowClient()
        for start in range(0, len(metrics), 500):
            client.log_batch(run.info.run_id, metrics=metrics[start : start + 500])
        mlflow.log_table(result.table, artifact_file=f"tables/{spec.name}.json")
        mlflow.log_text(result.table.to_csv(index=False), f"tables/{spec.name}.csv")
        mlflow.log_text(result.units.to_csv(index=False), f"units/{spec.name}.csv")
        mlflow.log_dict(spec.model_dump(mode="json"), f"spec/{spec.name}.json")
        for name, figure in result.figures.items():
            mlflow.log_figure(figure, f"figures/{name}")
        return run.info.run_id
