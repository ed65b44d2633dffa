"""A real `mlflow server` on 127.0.0.1, on a sqlite file or a PostgreSQL server: a micro evaluation logs to it,
and its REST API gives the run back."""

import json
import os
import urllib.request
from contextlib import ExitStack

import pandas as pd
import pytest

from ptm.cli import main
from tests.conftest import micro_cli
from tests.servers import mlflow_server as mlflow_server_at
from tests.servers import postgres_server


@pytest.fixture(params=["sqlite", "postgresql"])
def mlflow_server(request, tmp_path):
    """A real tracking server on a sqlite file, or on a PostgreSQL server of its own."""
    with ExitStack() as stack:
        store = (
            f"sqlite:///{tmp_path / 'server.db'}"
            if request.param == "sqlite"
            else stack.enter_context(postgres_server("mlflow"))
        )
        yield stack.enter_context(mlflow_server_at(store, tmp_path / "artifacts", tmp_path))


def _post(url: str, path: str, body: dict) -> dict:
    request = urllib.request.Request(
        f"{url}{path}", data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}
    )
    with urllib.request.urlopen(request, timeout=30) as answer:
        return json.loads(answer.read())


@pytest.mark.slow  # worker processes, a server or a sweep: not in the fast loop
def test_an_evaluation_logs_to_a_real_server_and_reads_back_over_rest(
    mlflow_server, micro_world, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    assert (
        main(
            [
                "evaluate",
                "table5",
                *micro_cli(micro_world["root"]),
                "--set",
                "components=oracle",
                "--tracking-uri",
                mlflow_server,
                "--outputs",
                str(tmp_path),
                "--quiet",
            ]
        )
        == 0
    )
    assert "MLFLOW_TRACKING_URI" not in os.environ or os.environ["MLFLOW_TRACKING_URI"] != mlflow_server
    with urllib.request.urlopen(
        f"{mlflow_server}/api/2.0/mlflow/experiments/get-by-name?experiment_name=ptm", timeout=30
    ) as answer:
        experiment = json.loads(answer.read())["experiment"]["experiment_id"]
    runs = _post(mlflow_server, "/api/2.0/mlflow/runs/search", {"experiment_ids": [experiment]})["runs"]
    assert len(runs) == 1
    tags = {tag["key"]: tag["value"] for tag in runs[0]["data"]["tags"]}
    assert tags["stage"] == "evaluate@table5" and tags["profile"] == "micro" and tags["components"] == "oracle C, L, R"
    metrics = {metric["key"]: metric["value"] for metric in runs[0]["data"]["metrics"]}
    written = pd.read_csv(tmp_path / "results" / "table5.csv")  # the table the same run wrote beside its data
    for distance in (0.5, 1.0):
        row = written[(written["method"] == "c") & (written["distance_m"] == distance)].iloc[0]
        assert metrics[f"table5.c.success_pct.distance_m_{distance:g}"] == pytest.approx(row["success_pct"])
    params = {param["key"]: param["value"] for param in runs[0]["data"]["params"]}
    assert params["nav.success_radius_m"] == "0.5"
    run_id = runs[0]["info"]["run_id"]
    with urllib.request.urlopen(
        f"{mlflow_server}/api/2.0/mlflow/artifacts/list?run_id={run_id}&path=tables", timeout=30
    ) as answer:
        files = {entry["path"] for entry in json.loads(answer.read())["files"]}
    assert {"tables/table5.csv", "tables/table5.json"} <= files


@pytest.mark.slow  # a server or a sweep: not in the fast loop
def test_an_evaluation_a_sweep_and_the_report_work_against_a_server_on_postgresql(micro_world, tmp_path, monkeypatch):
    import yaml

    from tests.conftest import REPO

    monkeypatch.chdir(tmp_path)
    spec = yaml.safe_load((REPO / "sweeps" / "ptm_success.yaml").read_text())
    spec.update({"name": "pgstudy", "trials": 2, "lengths": [200], "pruner": {"name": "none"}})
    (tmp_path / "pgstudy.yaml").write_text(yaml.safe_dump(spec))
    with postgres_server("mlflow") as store, mlflow_server_at(store, tmp_path / "artifacts", tmp_path) as url:
        common = [*micro_cli(micro_world["root"]), "--set", "components=oracle", "--tracking-uri", url, "--quiet"]
        assert main(["evaluate", "table5", *common, "--outputs", str(tmp_path)]) == 0
        assert main(["sweep", str(tmp_path / "pgstudy.yaml"), *common]) == 0
        assert main(["report", *common, "--out", str(tmp_path / "reports")]) == 0
        from mlflow.tracking import MlflowClient

        client = MlflowClient(tracking_uri=url)
        runs = client.search_runs([client.get_experiment_by_name("ptm").experiment_id])
    stages = [run.data.tags["stage"] for run in runs]
    assert sorted(set(stages)) == ["evaluate@table5", "report", "sweep@pgstudy"]
    assert sum(run.data.tags.get("mlflow.parentRunId") is not None for run in runs) == 2  # one nested run per trial
    markdown = (tmp_path / "reports" / "report.md").read_text()
    for run in runs:
        if run.data.tags["stage"] != "report" and "mlflow.parentRunId" not in run.data.tags:
            assert run.info.run_id in markdown  # the report read the evaluation and the study back from the server
    assert "Threshold sweeps (validation houses)" in markdown
