"""`ptm bench pipeline`: the stages it runs, in which order, in which tree, and the ratios it prints."""

import json
import os
import shutil
import subprocess
import sys
import time

import pytest
import yaml

from ptm.bench.pipeline import bench_pipeline, copy_tree_files, interleaved, parse_dag, stages_to_run
from ptm.errors import InputError
from ptm.profiling import CPU_ENV, recorded_cpu_s
from tests.conftest import REPO

DOT = """strict digraph {
"params";
"envs";
"render";
"explore";
"report";
"params" -> "envs";
"envs" -> "render";
"envs" -> "explore";
"render" -> "report";
"explore" -> "report";
}
"""


def test_a_target_brings_what_it_needs_upstream_first_and_nothing_else():
    upstream = parse_dag(DOT)
    assert upstream == {
        "params": set(),
        "envs": {"params"},
        "render": {"envs"},
        "explore": {"envs"},
        "report": {"render", "explore"},
    }
    assert stages_to_run(upstream, ["render"]) == ["params", "envs", "render"]
    assert stages_to_run(upstream, None) == ["params", "envs", "explore", "render", "report"]  # ties by name


def test_two_commits_whose_stages_depend_differently_each_run_theirs_after_their_upstream():
    """This tree's sweep needs L; the other commit's sweep did not say so and sorts before `train-l` by name:
    the one order runs `train-l` first for both."""
    this = {"params": set(), "train-l": {"params"}, "sweep_sptm": {"params", "train-l"}}
    other = {"params": set(), "train-l": {"params"}, "sweep_sptm": {"params"}}
    assert interleaved([this, other]) == ["params", "train-l", "sweep_sptm"]
    assert interleaved([other]) == ["params", "sweep_sptm", "train-l"]  # alone, name order breaks the tie
    assert interleaved([other, {"report": {"sweep_sptm"}}]) == ["params", "sweep_sptm", "train-l", "report"]


def test_an_unknown_stage_is_refused_by_name():
    with pytest.raises(InputError, match="no stage 'evaluate@table9'"):
        stages_to_run(parse_dag(DOT), ["render", "evaluate@table9"])


@pytest.mark.slow
def test_this_tree_runs_beside_its_commit_with_ratios_of_their_seconds(tmp_path):
    clone = tmp_path / "clone"  # this checkout as a commit of its own
    clone.mkdir()
    copy_tree_files(REPO, clone)
    for command in (["init", "-q"], ["add", "-A"], ["-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "c"]):
        subprocess.run(["git", *command], cwd=clone, check=True, capture_output=True)
    document = yaml.safe_load((clone / "params.yaml").read_text())
    document["seed"] = 4321  # an uncommitted change: the tree has it, its commit does not
    (clone / "params.yaml").write_text(yaml.safe_dump(document, sort_keys=False))
    out = tmp_path / "bench"
    result = bench_pipeline(clone, "micro", ["params"], "HEAD", top=2, out=out)

    assert result["commit"].endswith("+changes") and not result["against"]["commit"].endswith("+changes")
    assert yaml.safe_load((out / "this" / "data" / "params.yaml").read_text())["seed"] == 4321
    assert yaml.safe_load((out / "against" / "data" / "params.yaml").read_text())["seed"] != 4321
    for run in (result, result["against"]):
        assert run["order"] == ["params"] and list(run["stages"]) == ["params"]
        assert run["total_wall_s"] == run["stages"]["params"]["wall_s"] > 0
        assert run["stages"]["params"]["cpu_s"] > 0  # dvc's and the verb's, children of the bench
    assert result["ratio_total"] == round(result["total_wall_s"] / result["against"]["total_wall_s"], 3)
    assert result["ratio_by_stage"] == {"params": result["ratio_total"]}
    functions = result["top"]["params"]["cumulative"]
    assert len(functions) == 2 and functions[0]["cumulative_s"] >= functions[1]["cumulative_s"]
    assert all(row["function"].startswith("ptm/") and not row["function"].startswith("ptm/cli/") for row in functions)
    assert any(row["function"].startswith("ptm/config.py") for row in functions)  # `ptm params` resolves params
    own = result["top"]["params"]["self"]
    assert len(own) == 2 and own[0]["self_s"] >= own[1]["self_s"] >= 0  # `ptm params` runs for milliseconds


@pytest.mark.slow
def test_the_verb_prints_one_json_line_and_the_stages_a_target_needs(tmp_path):
    command = [sys.executable, "-m", "ptm.cli", "bench", "pipeline", "--profile", "micro", "--stages", "envs"]
    done = subprocess.run([*command, "--json", "--out", str(tmp_path / "b")], cwd=REPO, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["order"] == ["params", "envs"] and set(result["stages"]) == {"params", "envs"}
    assert "against" not in result
    assert (tmp_path / "b" / "this" / "data" / "envs" / "index.json").is_file()  # the stage ran for real


@pytest.mark.slow
def test_a_finished_runs_data_lets_the_named_stage_run_alone_in_both_trees(tmp_path):
    first = bench_pipeline(REPO, "micro", ["envs"], None, top=0, out=tmp_path / "first")
    assert first["order"] == ["params", "envs"]
    with pytest.raises(InputError, match="a run of profile 'micro', not 'tiny'"):
        bench_pipeline(
            REPO, "tiny", ["explore"], None, top=0, out=tmp_path / "wrong", data_from=tmp_path / "first" / "this"
        )
    result = bench_pipeline(
        REPO, "micro", ["explore"], "HEAD", top=0, out=tmp_path / "b", data_from=tmp_path / "first" / "this"
    )
    assert result["order"] == result["against"]["order"] == ["explore"]  # params and envs came with the data
    for tree in ("this", "against"):
        assert (tmp_path / "b" / tree / "data" / "explore").is_dir()
    assert result["ratio_by_stage"] == {"explore": result["ratio_total"]}


WORKER_CPU = """
import sys, time
from ptm.parallel import fan_out
from tests.test_bench_pipeline import burn
for _ in fan_out(burn, [(0.4,)] * 4, workers=2, preload=[], threads=1):
    pass
"""


def burn(seconds: float) -> float:
    """Spin on this process's CPU for `seconds`."""
    start = time.process_time()
    while time.process_time() - start < seconds:
        pass
    return seconds


@pytest.mark.slow
def test_fork_server_workers_record_the_cpu_seconds_no_parent_counts(tmp_path):
    env = {**os.environ, CPU_ENV: str(tmp_path / "cpu"), "PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, "-c", WORKER_CPU], cwd=REPO, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert len(list((tmp_path / "cpu").glob("*.cpu"))) == 2  # one file per worker, none from the requester
    assert recorded_cpu_s(tmp_path / "cpu") >= 4 * 0.4  # the spinning, at least, that RUSAGE_CHILDREN misses


@pytest.mark.slow
def test_a_verb_counts_its_pool_workers_cpu_seconds_in_its_stage_timing(micro_world, tmp_path):
    """`ptm render` on one worker does its work in its own process; on two, in fork-server workers."""
    seconds = {}
    for workers in (1, 2):
        data = tmp_path / f"data{workers}"
        shutil.copytree(micro_world["root"] / "envs", data / "envs")
        command = ["render", "--params", str(REPO / "params.yaml"), "--profile", "micro", "--data", str(data)]
        command += ["--outputs", str(tmp_path / f"out{workers}"), "--workers", str(workers), "--no-mlflow", "--quiet"]
        done = subprocess.run([sys.executable, "-m", "ptm.cli", *command], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        seconds[workers] = json.loads((tmp_path / f"out{workers}" / "metrics" / "timings" / "render.json").read_text())
    assert seconds[2]["cpu_s"] >= 0.6 * seconds[1]["cpu_s"]  # not the parent's waiting alone
