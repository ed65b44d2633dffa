"""The DVC stages run for real on the micro profile, in a throwaway git + DVC repository."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

from tests.conftest import REPO


def _run(command, cwd, env):
    result = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout


def test_dvc_repro_runs_every_stage_on_micro(tmp_path):
    bin_dir = Path(sys.executable).parent
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}", "PTM_NO_PROGRESS": "1",
           "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path / 'mlflow.db'}",
           "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@t"}
    work = tmp_path / "repo"
    shutil.copytree(REPO / "ptm", work / "ptm", ignore=shutil.ignore_patterns("__pycache__"))
    params = yaml.safe_load((REPO / "params.yaml").read_text())
    params["profile"] = "micro"
    (work / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    shutil.copy(REPO / "dvc.yaml", work / "dvc.yaml")
    _run(["git", "init", "-q"], work, env)
    _run([str(bin_dir / "dvc"), "init", "-q"], work, env)
    _run([str(bin_dir / "dvc"), "config", "core.analytics", "false"], work, env)
    _run([str(bin_dir / "dvc"), "repro"], work, env)
    lock = yaml.safe_load((work / "dvc.lock").read_text())
    tables = ("table1", "table2", "table3", "table4", "table5", "figure5")
    training = ("train-encoder", "embeddings", "train-c", "train-c_nohint", "train-l", "train-r",
                "train-sptm_retrieval", "train-sptm_locomotion")
    assert set(lock["stages"]) == {"envs", "render", "explore", "calibrate", *training,
                                   *(f"evaluate@{name}" for name in tables)}
    assert lock["stages"]["envs"]["params"]["params.yaml"]["profile"] == "micro"
    envs = json.loads((work / "metrics" / "envs.json").read_text())
    assert envs["houses"] == 2 and envs["regions_at_agent_radius"] == 1
    assert json.loads((work / "metrics" / "explore.json").read_text())["exploration_steps"] == 600
    assert (work / "data" / "obs" / "test_000" / "index.json").is_file()
    calibration = json.loads((work / "metrics" / "calibrate.json").read_text())
    assert calibration["pairs"] == 120 and 0.5 < calibration["curve_reach_m"] < 10
    import pandas as pd

    table1 = pd.read_csv(work / "results" / "table1.csv")
    assert len(table1) == 5 * 3 and (table1["episodes"] == 6).all()  # methods x lengths, every episode run
    assert table1["coverage_pct"].between(0, 100).all() and table1["success_pct"].between(0, 100).all()
    assert (table1["components"] == "learned C, L, R (frozen encoder)").all()  # the default components
    assert (work / "results" / "figure5.csv").is_file() and (work / "results" / "figure5.png").is_file()
    table5 = pd.read_csv(work / "results" / "table5.csv")
    assert set(table5["method"]) == {"C", "C w/o delta p"} and table5["pairs"].sum() > 0
    for network in ("encoder", "c", "c_nohint", "l", "r", "sptm_retrieval", "sptm_locomotion"):
        assert (work / "data" / "models" / network / "weights.pt").is_file(), network
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=env["MLFLOW_TRACKING_URI"])
    runs = client.search_runs([client.get_experiment_by_name("ptm").experiment_id])
    assert {run.data.tags["stage"] for run in runs} == ({f"evaluate-{name}" for name in tables} |
                                                         {f"train@{name}" for name in ("encoder", "c", "c_warm",
                                                          "c_nohint", "c_nohint_warm", "l_pretrain", "l", "r",
                                                          "sptm_retrieval",
                                                          "sptm_locomotion")})
    curves = client.get_metric_history(next(run.info.run_id for run in runs
                                            if run.data.tags["stage"] == "train@r"), "train_loss_step")
    assert len(curves) >= 2  # training curves reach MLflow step by step
    assert all(run.data.tags["profile"] == "micro" and run.data.tags["git_commit"] for run in runs)
    again = _run([str(bin_dir / "dvc"), "repro"], work, env)
    assert all(f"Stage '{stage}' didn't change" in again for stage in ("envs", "render", "explore", "train-c")), again
    status = _run([str(bin_dir / "dvc"), "status"], work, env)
    assert "up to date" in status.lower() or "unchanged" in status.lower(), status
    params["profiles"]["micro"]["explore"]["trajectories_per_house"] = 3
    (work / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    status = _run([str(bin_dir / "dvc"), "status"], work, env)
    assert "explore" in status and "envs:" not in status and "render:" not in status, status
