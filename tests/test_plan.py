"""`ptm plan`: the work model, the timings each verb writes, and the scaling, against values worked by hand."""

from __future__ import annotations

import json

import pytest
import yaml

from ptm.cli import main
from ptm.config import load_params
from ptm.errors import InputError
from ptm.io import ArtifactError, write_json_atomic
from ptm.plan.predict import MeasuredRun, plan_stages
from ptm.plan.slice import run_slice, slice_document
from ptm.plan.timings import TIMINGS, Timing, read_timings
from ptm.plan.work import StageWork, profile_work
from tests.conftest import REPO, micro_cli


def _run(micro, tmp_path, scale: float, walls: dict[str, float], cpus: dict[str, float]) -> MeasuredRun:
    work = {
        "render": StageWork("render", 100.0 * scale, "px", 4),
        "train-r": StageWork("train-r", 10.0 * scale, "samples", 1),
        "envs": StageWork("envs", 1.0, "", 1),
    }
    timings = {stage: Timing(stage, "micro", walls[stage], cpus[stage], 2) for stage in walls}
    return MeasuredRun(micro, work, timings, tmp_path)


def test_one_measured_run_scales_each_stage_past_the_smallest_stage_s_time(micro, tmp_path):
    run = _run(
        micro,
        tmp_path,
        1.0,
        {"render": 22.0, "train-r": 12.0, "envs": 2.0},
        {"render": 42.0, "train-r": 22.0, "envs": 2.0},
    )
    target = [StageWork("render", 1000.0, "px", 40), StageWork("train-r", 30.0, "samples", 1)]
    plans = {plan.stage: plan for plan in plan_stages(target, [run], micro, cpus=8)}
    # the fixed cost is the smallest stage's 2 s; render: 10x the work over min(8, 40) workers, not min(2, 4)
    assert plans["render"].wall_s == pytest.approx(2 + 20 * 10 * 2 / 8)
    assert plans["render"].cpu_s == pytest.approx(2 + 40 * 10)
    # a training stage keeps the measured run's parallelism: 3x the work, 3x the time past the fixed cost
    assert plans["train-r"].wall_s == pytest.approx(2 + 10 * 3) and plans["train-r"].cpu_s == pytest.approx(2 + 20 * 3)
    fast = plan_stages(target, [run], micro, cpus=8, gpus=1, gpu_speedup=5.0)
    assert {plan.stage: plan.wall_s for plan in fast}["train-r"] == pytest.approx(2 + 30 / 5)
    with pytest.raises(InputError, match="--gpu-speedup"):
        plan_stages(target, [run], micro, cpus=8, gpus=1)


def test_two_measured_runs_split_a_stage_s_fixed_cost_from_its_cost_per_work(micro, tmp_path):
    # train-r took 8 s at 10 samples and 26 s at 40: 18 s / 30 = 0.6 s per sample past a fixed 8 - 6 = 2 s;
    # its CPU time 20 s and 50 s: 1 s per sample past a fixed 10 s
    small = _run(micro, tmp_path, 1.0, {"train-r": 8.0, "envs": 2.0}, {"train-r": 20.0, "envs": 2.0})
    large = _run(micro, tmp_path, 4.0, {"train-r": 26.0, "envs": 2.0}, {"train-r": 50.0, "envs": 2.0})
    plans = plan_stages([StageWork("train-r", 100.0, "samples", 1)], [small, large], micro, cpus=2)
    assert plans[0].wall_s == pytest.approx(2 + 0.6 * 100)
    assert plans[0].cpu_s == pytest.approx(10 + 1 * 100)


def test_the_work_model_counts_what_params_ask_for(micro):
    """Counts worked out from the micro profile's params by hand (params.yaml's micro block)."""
    work = {stage.stage: stage for stage in profile_work(micro, REPO / "experiments", REPO / "sweeps")}
    houses = 1 + 1 + 1 + 1  # train, test, val, the imported apartment
    assert work["envs"].counts["houses"] == houses
    assert work["explore"].counts["exploration_steps"] == houses * 1 * 300
    assert work["calibrate"].counts["pairs"] == 1 * 120
    assert work["table1"].counts["episodes"] == 5 * 3 * 1 * 6  # methods x lengths x test houses x episodes
    assert work["figure4"].parallel == 1 and work["table1"].parallel == 1 * 1  # houses x sequences (micro: 1 x 1)
    assert work["ablation"].counts["episodes"] == (10 + 5) * 1 * 1 * 6  # PTM's 10 and SPTM's 5, the longest length
    assert work["sweep-pipeline"].counts["trials"] == 4 and work["sweep-pipeline"].parallel == 4
    assert work["sweep-sptm"].counts["trials"] == 4  # sweeps/sptm.yaml's four trials of SPTM
    assert work["table1_sptm_swept"].counts["episodes"] == 2 * 1 * 1 * 6  # two methods, the longest length only
    tiny = {
        stage.stage: stage
        for stage in profile_work(load_params(REPO / "params.yaml", "tiny"), REPO / "experiments", REPO / "sweeps")
    }
    assert tiny["explore"].counts["exploration_steps"] == 8 * 2 * 2000  # 2 sequences a house (tiny's metrics: 32000)
    assert tiny["table1"].counts["episodes"] == 5 * 3 * 2 * 2 * 20  # methods x lengths x houses x sequences x episodes
    assert tiny["figure4"].parallel == 2 and tiny["table4"].parallel == 4  # figure4 draws sequence 0 alone
    # tiny's panoramas: 8 houses x 75 m^2 / 0.25^2 at 64 x 171 pixels; micro's 4 x 27 m^2 / 0.5^2 at 32 x 84
    assert tiny["render"].driver / work["render"].driver == pytest.approx(
        (8 * 75 / 0.0625 * 64 * 171) / (4 * 27 / 0.25 * 32 * 84)
    )


def test_timings_name_the_file_that_breaks_them(tmp_path):
    with pytest.raises(ArtifactError, match="no stage timings"):
        read_timings(tmp_path)
    write_json_atomic(tmp_path / TIMINGS / "render.json", {"stage": "render", "wall_s": "slow"})
    with pytest.raises(ArtifactError, match=r"render\.json: expected stage, profile, wall_s"):
        read_timings(tmp_path)


def test_a_verb_that_writes_its_metrics_writes_its_time(micro_world, tmp_path):
    outputs = tmp_path / "out"
    assert main(["truth", *micro_cli(micro_world["root"]), "--outputs", str(outputs), "--no-mlflow"]) == 0
    timing = json.loads((outputs / "metrics" / TIMINGS / "truth.json").read_text())
    assert timing["stage"] == "truth" and timing["profile"] == "micro"
    assert 0 < timing["wall_s"] < 600 and timing["cpu_s"] >= 0 and timing["cpus"] >= 1


def test_a_slice_keeps_the_profile_s_sizes_and_scales_only_its_counts(tmp_path):
    document = slice_document(REPO / "params.yaml", "tiny", 0.25)
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    sliced, tiny = load_params(path), load_params(REPO / "params.yaml", "tiny")
    assert sliced.profile == "tiny_slice" and document["profile"] == "tiny_slice"
    # tiny's counts (params.yaml's base sections) by hand: 20000 / 4, 900 / 4, 50 / 4 = 12.5 (rounds to even),
    # 2 sequences / 4 = 0.5 (rounds to 0: at least 1); episodes stay 20
    assert sliced.training.encoder_samples == 5000 and sliced.training.c.actor_critic.updates == 225
    assert sliced.training.c.actor_critic.critic_warmup == 12 and sliced.explore.sequences_per_house == 1
    assert sliced.nav.episodes_per_house == 20
    assert sliced.explore.trajectories_per_house == 15 and sliced.oracle.calibration_pairs_per_house == 75
    for section in ("world", "camera", "render", "networks", "memory"):
        assert getattr(sliced, section) == getattr(tiny, section), section  # sizes are the target's
    assert sliced.training.encoder_epochs == 5 and sliced.explore.lengths == (500, 1000, 2000)
    work = {stage.stage: stage for stage in profile_work(sliced, REPO / "experiments", REPO / "sweeps")}
    full = {stage.stage: stage for stage in profile_work(tiny, REPO / "experiments", REPO / "sweeps")}
    assert work["train-encoder"].driver / full["train-encoder"].driver == pytest.approx(0.25)
    assert work["render"].driver == full["render"].driver  # the same houses at the same resolution
    # table1 on one sequence of each test house instead of two: its maps and episodes both halve
    assert work["table1"].driver / full["table1"].driver == pytest.approx(0.5)
    assert (work["table1"].parallel, full["table1"].parallel) == (2, 4)  # shares: 2 test houses x 1 or 2 sequences
    one = slice_document(REPO / "params.yaml", "micro", 0.05)["profiles"]["micro_slice"]
    assert (
        one["training"]["c"]["actor_critic"]["updates"] == 1
        and one["training"]["c"]["actor_critic"]["critic_warmup"] == 1
    )  # 20, 5 x 0.05: at least 1
    with pytest.raises(InputError, match=r"--fraction 0.01 leaves counts .*training\.l\.label_pairs.*got 2"):
        slice_document(REPO / "params.yaml", "micro", 0.01)  # micro's 200 labelled pairs x 0.01
    for fraction in (0.0, 1.5):
        with pytest.raises(InputError, match=f"--fraction {fraction:g}: expected a share"):
            slice_document(REPO / "params.yaml", "tiny", fraction)


def test_a_slice_run_refuses_a_folder_that_holds_something_else(tmp_path):
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="not empty and not a whole slice workspace"):
        run_slice(REPO, REPO / "params.yaml", "micro", 0.5, tmp_path / "other")
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "params.yaml").write_text(
        yaml.safe_dump(slice_document(REPO / "params.yaml", "micro", 0.5), sort_keys=False)
    )
    with pytest.raises(InputError, match="holds a run of another slice"):
        run_slice(REPO, REPO / "params.yaml", "micro", 0.25, tmp_path / "half")
    assert (tmp_path / "other" / "notes.txt").read_text() == "mine"  # nothing was touched
