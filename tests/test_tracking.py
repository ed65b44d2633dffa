"""A real `mlflow server` on 127.0.0.1: a micro evaluation logs to it, and its REST API gives the run back."""

import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pandas as pd
import pytest

from ptm.cli import main
from tests.conftest import micro_cli


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture()
def mlflow_server(tmp_path):
    port = _free_port()
    command = [
        str(Path(sys.executable).parent / "mlflow"),
        "server",
        "--host",
        "127.0.0.1",
        "--port",
        str(port),
        "--backend-store-uri",
        f"sqlite:///{tmp_path / 'server.db'}",
        "--artifacts-destination",
        str(tmp_path / "artifacts"),
        "--workers",
        "1",
    ]
    server = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(120):  # bounded: at most a minute
            try:
                with urllib.request.urlopen(f"{url}/health", timeout=2) as answer:
                    if answer.status == 200:
                        break
            except OSError:
                time.sleep(0.5)
        else:
            pytest.fail("mlflow server did not answer /health within a minute")
        yield url
    finally:
        server.terminate()
        server.wait(timeout=30)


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
