"""The DVC stages run for real on the micro profile, in a throwaway git + DVC repository."""

import copy
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from ptm.experiments.spec import experiment_names, load_experiment
from ptm.plan.slice import pipeline_workspace
from ptm.workspace_env import pipeline_env
from tests.conftest import REPO


def _run(command, cwd, env):
    result = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout


def test_dvc_repro_runs_every_stage_on_micro(tmp_path):
    bin_dir = Path(sys.executable).parent
    env = pipeline_env(tmp_path / "mlflow.db")
    work = tmp_path / "repo"
    params = yaml.safe_load((REPO / "params.yaml").read_text())
    params["profile"] = "micro"
    pipeline_workspace(REPO, work, params)
    _run([str(bin_dir / "dvc"), "repro"], work, env)
    lock = yaml.safe_load((work / "dvc.lock").read_text())
    tables = experiment_names(REPO / "experiments")
    training = (
        "train-encoder",
        "embeddings",
        "train-c",
        "train-c_nohint",
        "train-l",
        "train-r",
        "train-locator",
        "train-sptm_retrieval",
        "train-sptm_locomotion",
    )
    assert set(lock["stages"]) == {
        "params",
        "envs",
        "render",
        "explore",
        "truth",
        "calibrate",
        *training,
        *(f"evaluate@{name}" for name in tables if name not in ("table1_swept", "table1_sptm_swept")),
        "sweep",
        "sweep_sptm",
        "evaluate_swept@table1_swept",
        "evaluate_swept@table1_sptm_swept",
        *(f"evaluate_oracle@{name}" for name in ("table1", "table2", "table3", "table4", "table5")),
        "report",
    }
    assert lock["stages"]["envs"]["params"]["data/params.yaml"]["profile"] == "micro"
    envs = json.loads((work / "metrics" / "envs.json").read_text())
    assert envs["houses"] == 4 and envs["meshes"] == ["apartment"] and envs["regions_at_agent_radius"] == 1
    assert json.loads((work / "metrics" / "explore.json").read_text())["exploration_steps"] == 1200
    assert (work / "data" / "obs" / "test_000" / "index.json").is_file()
    calibration = json.loads((work / "metrics" / "calibrate.json").read_text())
    assert calibration["pairs"] == 120 and 0.5 < calibration["curve_reach_m"] < 10
    import pandas as pd

    table1 = pd.read_csv(work / "results" / "table1.csv")
    assert len(table1) == 5 * 3 and (table1["episodes"] == 6).all()  # methods x lengths, every episode run
    oracle = pd.read_csv(work / "oracle" / "results" / "table1.csv")  # the same table on the oracles
    assert oracle["components"].str.startswith("oracle").all() and len(oracle) == len(table1)
    assert not table1["components"].str.startswith("oracle").any()
    assert table1["coverage_pct"].between(0, 100).all() and table1["success_pct"].between(0, 100).all()
    assert (table1["components"] == "learned C, L, R (frozen encoder)").all()  # the default components
    assert (work / "results" / "figure5.csv").is_file() and (work / "results" / "figure5.png").is_file()
    metrics = {path.stem for path in (work / "metrics").glob("*.json")}
    assert {path.stem for path in (work / "metrics" / "timings").glob("*.json")} == metrics  # each stage timed
    planned = json.loads(_run([str(bin_dir / "ptm"), "plan", "--measured", ".", "--json"], work, env).splitlines()[-1])
    rows = {row["stage"]: row for row in planned["stages"]}
    explored = json.loads((work / "metrics" / "explore.json").read_text())
    assert rows["explore"]["exploration_steps"] == explored["exploration_steps"]
    assert rows["explore"]["trajectories"] == explored["trajectories"]
    assert rows["calibrate"]["pairs"] == calibration["pairs"]
    assert rows["train-l"]["labels"] == json.loads((work / "metrics" / "train-l.json").read_text())["labels"]
    assert rows["table1"]["episodes"] == table1["episodes"].sum()  # the plan's work is the work the run did
    table5 = pd.read_csv(work / "results" / "table5.csv")
    assert set(table5["method"]) == {"c", "c_no_hint", "c_no_hint_fix"} and table5["pairs"].sum() > 0
    for network in ("encoder", "c", "c_nohint", "l", "r", "locator", "sptm_retrieval", "sptm_locomotion"):
        assert (work / "data" / "models" / network / "weights.pt").is_file(), network
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=env["MLFLOW_TRACKING_URI"])
    runs = client.search_runs([client.get_experiment_by_name("ptm").experiment_id])
    assert {run.data.tags["stage"] for run in runs} == (
        {f"evaluate@{name}" for name in tables}
        | {"envs", "render", "explore", "truth", "calibrate", "report", "sweep@pipeline", "sweep@sptm"}
        | {
            f"train@{name}"
            for name in (
                "encoder",
                "c",
                "c_imitation",
                "c_nohint",
                "c_nohint_imitation",
                "l_pretrain",
                "l",
                "locator",
                "r",
                "sptm_retrieval",
                "sptm_locomotion",
            )
        }
    )
    curves = client.get_metric_history(
        next(run.info.run_id for run in runs if run.data.tags["stage"] == "train@r"), "train_loss_step"
    )
    assert len(curves) >= 2  # training curves reach MLflow step by step
    assert all(run.data.tags["profile"] == "micro" and run.data.tags["git_commit"] for run in runs)
    markdown = (work / "reports" / "report.md").read_text()
    evaluations = [run for run in runs if run.data.tags["stage"].startswith("evaluate@")]
    assert all(run.info.run_id in markdown for run in evaluations)  # the report is this run's MLflow store
    assert "learned C, L, R (frozen encoder)" in markdown and "## Training curves" in markdown
    assert "## Threshold sweeps (validation houses)" in markdown and "## Table 1 with swept thresholds" in markdown
    assert "pipeline-pareto_front.png" in markdown  # the pipeline's two-objective study: success against vertices
    best = yaml.safe_load((work / "sweeps" / "pipeline" / "best.yaml").read_text())
    swept = pd.read_csv(work / "results" / "table1_swept.csv")
    ours = swept[swept["method"] == "ptm_swept"]
    assert ours["theta_sparsify"].tolist() == pytest.approx([best["thresholds"]["sparsify"]] * len(ours))
    assert "## Table 1's SPTM with swept thresholds" in markdown and "| s_reach |" in markdown  # SPTM's own sweep
    assert (work / "reports" / "report.html").stat().st_size > 50_000  # figures embedded
    plots = json.loads(_run([str(bin_dir / "dvc"), "plots", "show", "--json"], work, env))["data"]
    success = plots["results/table1.csv"][0]["content"]
    assert success["encoding"]["x"]["field"] == "length" and success["encoding"]["color"]["field"] == "method"
    assert {row["method"] for row in success["data"]["values"]} == set(table1["method"])  # one line per method
    again = _run([str(bin_dir / "dvc"), "repro"], work, env)
    assert all(f"Stage '{stage}' didn't change" in again for stage in ("envs", "render", "explore", "train-c")), again
    status = _run([str(bin_dir / "dvc"), "status"], work, env)
    assert "up to date" in status.lower() or "unchanged" in status.lower(), status
    spec = work / "experiments" / "table5.yaml"
    spec.write_text(spec.read_text().replace("tolerance_m: 0.2", "tolerance_m: 0.25"))
    status = _run([str(bin_dir / "dvc"), "status"], work, env)
    stale = {line.strip().rstrip(":") for line in status.splitlines() if line and not line.startswith("\t")}
    # one experiment's YAML re-runs that experiment, on the learned networks and on the oracles (and then the report)
    assert stale == {"evaluate@table5", "evaluate_oracle@table5"}, status
    spec.write_text(spec.read_text().replace("tolerance_m: 0.25", "tolerance_m: 0.2"))
    assert _stale_after(work, bin_dir, env, params, ("tiny", "explore", "trajectories_per_house", 3)) == set()
    assert _stale_after(work, bin_dir, env, params, ("micro", "explore", "trajectories_per_house", 3)) == {
        "explore",
        "calibrate",
    }  # the two stages that read the whole explore section
    stages = yaml.safe_load((work / "dvc.yaml").read_text())["stages"]
    evaluations = {f"{group}@{name}" for group in ("evaluate", "evaluate_swept") for name in stages[group]["foreach"]}
    evaluations |= {f"evaluate_oracle@{name}" for name in stages["evaluate_oracle"]["foreach"]}
    assert _stale_after(work, bin_dir, env, params, ("micro", "nav", "episodes_per_house", 5)) == evaluations | {
        "sweep",
        "sweep_sptm",
    }


def _stale_after(work: Path, bin_dir: Path, env: dict, params: dict, change: tuple[str, str, str, object]) -> set[str]:
    """The stages `dvc status` calls changed once the params stage has resolved params.yaml with one profile's
    key changed (the file is put back afterwards)."""
    profile, section, key, value = change
    original = (work / "params.yaml").read_text()
    changed = copy.deepcopy(params)
    changed["profiles"][profile].setdefault(section, {})[key] = value
    (work / "params.yaml").write_text(yaml.safe_dump(changed, sort_keys=False))
    _run([str(bin_dir / "dvc"), "repro", "--single-item", "params"], work, env)
    status = _run([str(bin_dir / "dvc"), "status"], work, env)
    (work / "params.yaml").write_text(original)
    _run([str(bin_dir / "dvc"), "repro", "--single-item", "params"], work, env)
    return {
        line.strip().rstrip(":")
        for line in status.splitlines()
        if line and not line.startswith("\t") and "up to date" not in line
    }


def test_the_pipeline_runs_every_shipped_experiment_with_its_own_evaluator():
    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    foreach = {**stages["evaluate"]["foreach"], **stages["evaluate_swept"]["foreach"]}
    assert sorted(foreach) == experiment_names(REPO / "experiments")
    assert "sweeps/${item.sweep}/best.yaml" in stages["evaluate_swept"]["do"]["deps"]
    for name, item in stages["evaluate_swept"]["foreach"].items():
        spec = load_experiment(REPO / "experiments" / f"{name}.yaml")
        assert spec.thresholds_from.endswith(f"sweeps/{item['sweep']}/best.yaml"), name
        sweep = "sweep" if item["sweep"] == "pipeline" else f"sweep_{item['sweep']}"
        assert f"sweeps/{item['sweep']}/best.yaml" in stages[sweep]["outs"][0], name  # the stage that writes it
    for name, item in foreach.items():
        assert load_experiment(REPO / "experiments" / f"{name}.yaml").evaluator == item["evaluator"], name
    assert {f"metrics/{name}.json" for name in foreach} <= set(stages["report"]["deps"])
