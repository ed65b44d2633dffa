from pathlib import Path

import numpy as np
import pytest
import yaml

from ptm.cli import main
from ptm.config import ParamsError, load_params, shadowed_edits, updated, value_at
from ptm.data.lattice import build_lattice
from ptm.sim.occupancy import OccupancyGrid, clearance_of
from tests.conftest import REPO


def _write(tmp_path, mutate):
    data = yaml.safe_load((REPO / "params.yaml").read_text())
    mutate(data)
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_every_profile_loads():
    for profile in ("micro", "tiny", "paper"):
        params = load_params(REPO / "params.yaml", profile)
        assert params.profile == profile
    assert load_params(REPO / "params.yaml").profile == "tiny"


def test_paper_profile_keeps_paper_sizes():
    paper = load_params(REPO / "params.yaml", "paper")
    assert (paper.camera.pano_height, paper.camera.pano_width, paper.camera.view_size) == (128, 342, 128)
    assert (paper.world.train_houses, paper.world.test_houses) == (20, 5)
    assert list(paper.explore.lengths) == [500, 1000, 2000]
    assert paper.world.min_area_m2 <= 294 <= paper.world.max_area_m2
    tiny = load_params(REPO / "params.yaml", "tiny")
    assert list(tiny.explore.lengths) == [500, 1000, 2000]
    assert tiny.world.train_houses >= 4 and tiny.world.test_houses >= 2 and tiny.world.min_area_m2 >= 60


def test_paper_profile_reads_views_within_nine_centimetres_of_the_agent():
    navigable = np.ones((40, 40), dtype=bool)  # 2 m x 2 m of open floor in 0.05 m cells
    grid = OccupancyGrid((0.0, 0.0), 0.05, navigable, clearance_of(navigable, 0.05), navigable)
    centimetres = np.linspace(0.0, 2.0, 201)
    x, y = (axis.ravel() for axis in np.meshgrid(centimetres, centimetres))  # every 1 cm of the floor

    def farthest(profile: str) -> float:
        lattice = build_lattice(grid, load_params(REPO / "params.yaml", profile).render.lattice_spacing_m)
        nodes = lattice.positions[lattice.nearest(x, y)]
        return float(np.hypot(nodes[:, 0] - x, nodes[:, 1] - y).max())

    # by hand: a point is at most half a cell's diagonal from its node, 0.125 * sqrt(2) / 2 = 0.088 m on the paper
    # profile, where the cache's views lift the full-map expert's cap at 3 m; tiny's 0.25 m leaves up to 0.177 m
    assert farthest("paper") <= 0.09
    assert farthest("tiny") > 0.17


def test_unknown_key_names_file_and_key(tmp_path):
    path = _write(tmp_path, lambda d: d["world"].update(wal_height_m=3.0))
    with pytest.raises(ParamsError, match=r"params.yaml: world.wal_height_m: Extra inputs"):
        load_params(path, "tiny")


def test_profile_override_error_points_at_profile(tmp_path):
    path = _write(tmp_path, lambda d: d["profiles"]["micro"]["render"].update(workers=0))
    with pytest.raises(ParamsError, match=r"profiles.micro.render.workers: .*greater than or equal to 1"):
        load_params(path, "micro")


def test_wrong_type_is_reported(tmp_path):
    path = _write(tmp_path, lambda d: d["motion"].update(forward_m="far"))
    with pytest.raises(ParamsError, match=r"motion.forward_m: .*number.*'far'"):
        load_params(path, "tiny")


def test_cross_field_rule(tmp_path):
    path = _write(tmp_path, lambda d: d["explore"].update(lengths=[500, 5000]))
    with pytest.raises(ParamsError, match=r"explore: .*lengths must be <= sequence_length"):
        load_params(path, "tiny")


@pytest.mark.parametrize(
    "section,key,value,expected",
    [
        ("camera", "near_m", 40.0, r"camera: near_m 40.0 must be below far_m 40.0"),
        (
            "nav",
            "goal_distance_m",
            [6.0, 4.0],
            r"nav.goal_distance_m: expected \[low, high\] metres with 0 <= low <= high",
        ),
        ("explore", "sequences_per_house", True, r"explore.sequences_per_house: expected an integer, got a boolean"),
        ("motion", "forward_m", False, r"motion.forward_m: expected a number, got a boolean"),
    ],
)
def test_values_that_cannot_make_sense_are_refused_at_load_time_naming_the_key(tmp_path, section, key, value, expected):
    path = _write(tmp_path, lambda d: d[section].update({key: value}))
    with pytest.raises(ParamsError, match=rf"params.yaml: {expected}"):
        load_params(path, "tiny")


def test_a_c_that_would_not_train_at_all_is_refused():
    overrides = ["training.c.imitation.rounds=0", "training.c.actor_critic.updates=0"]
    with pytest.raises(ParamsError, match=r"training.c: .*imitation.rounds and actor_critic.updates are both 0"):
        load_params(REPO / "params.yaml", "micro", overrides)
    assert (
        load_params(REPO / "params.yaml", "micro", overrides[:1]).training.c.actor_critic.updates > 0
    )  # one of them suffices


@pytest.mark.parametrize("key,value", [("l_directions", 24), ("r_matched_views", 3)])
def test_view_counts_must_divide_the_heading_bins(tmp_path, key, value):
    path = _write(tmp_path, lambda d: d["networks"].update({key: value}))
    with pytest.raises(ParamsError, match=rf"networks: .*{key} \({value}\) must divide heading_bins \(64\)"):
        load_params(path, "tiny")


def test_set_overrides_and_rejects_unknown_keys():
    params = load_params(REPO / "params.yaml", "micro", ["render.workers=1", "motion.turn_deg=30"])
    assert params.render.workers == 1 and params.motion.turn_deg == 30
    with pytest.raises(ParamsError, match=r"--set render.worker=1: unknown key 'render.worker'"):
        load_params(REPO / "params.yaml", "micro", ["render.worker=1"])
    with pytest.raises(ParamsError, match=r"expected key=value"):
        load_params(REPO / "params.yaml", "micro", ["render.workers"])


def test_unknown_profile_and_missing_file(tmp_path):
    with pytest.raises(ParamsError, match=r"profiles.huge: no such profile"):
        load_params(REPO / "params.yaml", "huge")
    with pytest.raises(ParamsError, match=r"no such params file"):
        load_params(tmp_path / "nope.yaml")


def test_dvc_stages_read_their_params_from_the_resolved_file_and_every_key_exists_in_every_profile(tmp_path):
    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    assert stages["params"]["cmd"] == "ptm params --out data/params.yaml"
    resolved = {}
    for profile in ("micro", "tiny", "paper"):
        path = tmp_path / f"{profile}.yaml"
        assert main(["params", "--profile", profile, "--out", str(path)]) == 0
        resolved[profile] = yaml.safe_load(path.read_text())
        assert load_params(path) == load_params(REPO / "params.yaml", profile)  # the file gives the same params back
    for name, stage in stages.items():
        stage = stage.get("do", stage)
        for entry in stage.get("params", []):
            assert isinstance(entry, dict) and list(entry) == ["data/params.yaml"], f"stage {name}: {entry}"
            for key in entry["data/params.yaml"]:
                for profile, data in resolved.items():
                    node = data
                    for part in key.split("."):
                        assert isinstance(node, dict) and part in node, f"stage {name}: {key} missing in {profile}"
                        node = node[part]


def test_components_are_named_by_the_roles_a_learned_run_hands_to_the_oracles(micro, micro_learned):
    from ptm.experiments.factory import components_label

    assert components_label(micro_learned) == "learned C, L, R (frozen encoder)"
    assert components_label(micro_learned, ["r", "c"]) == "learned L (frozen encoder); oracle C, R"
    own = updated(micro_learned, {"networks.sptm.encoder": "own"})
    assert components_label(own, ["c"]) == "learned L, R (frozen encoder; SPTM's own encoders); oracle C"
    assert components_label(micro_learned, ["c", "l", "r"]) == "oracle C, L, R"
    assert components_label(micro, ["l"]) == "oracle C, L, R"


def test_git_ignores_none_of_the_files_dvc_must_read_or_write_in_the_repository():
    """`dvc repro` refuses to run when git ignores dvc.lock (a fresh clone would fail at once)."""
    import subprocess

    for name in ("dvc.yaml", "dvc.lock", "params.yaml"):
        ignored = subprocess.run(["git", "check-ignore", "-q", name], cwd=REPO).returncode
        assert ignored == 1, f"{name} is ignored by git"


def test_a_steer_tolerance_finer_than_half_a_turn_is_refused():
    with pytest.raises(
        ParamsError,
        match=r"params.yaml: profile micro: oracle.c_steer_tolerance_deg \(5.0\) must be at least half of motion.turn_deg",
    ):
        load_params(REPO / "params.yaml", "micro", ["oracle.c_steer_tolerance_deg=5"])
    assert load_params(REPO / "params.yaml", "micro", ["oracle.c_steer_tolerance_deg=7.5"]).oracle  # half a turn: fine


def test_every_stage_that_loads_the_learned_components_depends_on_every_network_they_load():
    """A stage that navigates loads every network of `NETWORKS` (`LearnedComponents`), so DVC must run it after
    each of their trainings: a missing dependency let a sweep run before L existed."""
    from ptm.experiments.factory import NETWORKS

    stages = yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]
    navigating = {
        name: stage.get("do", stage) for name, stage in stages.items() if name.startswith(("evaluate", "sweep"))
    }
    assert {"evaluate", "evaluate_swept", "sweep", "sweep_sptm"} <= set(navigating)
    for name, stage in navigating.items():
        if "components=oracle" in stage["cmd"]:
            continue  # the oracle tables load no network
        missing = [net for net in NETWORKS if f"data/models/{net}" not in stage["deps"]]
        assert missing == [], f"stage {name} lacks {missing}"


def test_updated_sets_a_dotted_key_validated_and_leaves_the_rest(micro):
    changed = updated(micro, {"training.c.actor_critic.gamma": 0.5, "nav.fix.enabled": False})
    assert changed.training.c.actor_critic.gamma == 0.5 and changed.nav.fix.enabled is False
    assert changed.training.c.actor_critic.entropy == micro.training.c.actor_critic.entropy  # untouched: params.yaml's
    assert micro.training.c.actor_critic.gamma == 0.95  # the original is left as it was
    with pytest.raises(ParamsError, match=r"training\.c\.actor_critic\.gamma.*less than or equal to 1"):
        updated(micro, {"training.c.actor_critic.gamma": 2.0})
    with pytest.raises(ParamsError, match=r"unknown key 'training\.c\.gama'"):
        updated(micro, {"training.c.gama": 0.5})


def test_value_at_reads_a_dotted_key(micro):
    assert value_at(micro, "training.c.imitation.rounds") == 3  # micro's profile sets 3
    assert value_at(micro, "memory.sptm.subsampling") == 4  # params.yaml's base value


def test_ptm_params_prints_the_nested_profile_and_it_loads_back_as_itself(tmp_path, capsys):
    from ptm.cli import main

    assert main(["params", "--params", str(REPO / "params.yaml"), "--profile", "micro"]) in (0, None)
    printed = yaml.safe_load(capsys.readouterr().out)
    # micro's own values, nested by concern as params.yaml writes them
    assert printed["training"]["c"]["imitation"]["rounds"] == 3
    assert printed["training"]["c"]["actor_critic"]["updates"] == 20
    assert printed["nav"]["localization"]["samples"] == 40 and printed["nav"]["fix"]["enabled"] is True
    assert "c_updates" not in printed["training"] and "sptm_horizon" not in printed["nav"]
    (tmp_path / "resolved.yaml").write_text(yaml.safe_dump(printed))
    assert load_params(tmp_path / "resolved.yaml") == load_params(REPO / "params.yaml", "micro")


BASE_AND_PROFILE = """profile: micro
nav: {episodes_per_house: 20, step_budget: 500}
profiles:
  micro: {nav: {episodes_per_house: 6}}
"""


def test_an_edit_of_a_base_key_the_profile_sets_is_named_with_the_profile_s_key():
    changed = BASE_AND_PROFILE.replace("episodes_per_house: 20", "episodes_per_house: 4")
    (line,) = shadowed_edits(changed, BASE_AND_PROFILE, "micro", "params.yaml")
    assert line.startswith("params.yaml: nav.episodes_per_house is 4 (committed: 20)")
    assert "profiles.micro.nav.episodes_per_house: 6" in line
    assert "dvc exp run -S profiles.micro.nav.episodes_per_house=4" in line
    # a base key the profile leaves alone takes effect; so does the profile's own key; and another profile's run
    assert shadowed_edits(BASE_AND_PROFILE.replace("500", "900"), BASE_AND_PROFILE, "micro", "p") == []
    assert (
        shadowed_edits(
            BASE_AND_PROFILE.replace("episodes_per_house: 6", "episodes_per_house: 4"), BASE_AND_PROFILE, "micro", "p"
        )
        == []
    )
    assert shadowed_edits(changed, BASE_AND_PROFILE, "tiny", "p") == []
    assert shadowed_edits(BASE_AND_PROFILE, BASE_AND_PROFILE, "micro", "p") == []


@pytest.mark.slow  # a DVC workspace and two `dvc exp run`s of its first stage
def test_dvc_exp_run_refuses_a_set_the_profile_overrides_and_takes_the_profile_s_key(tmp_path):
    import subprocess
    import sys

    from ptm.plan.slice import pipeline_workspace
    from ptm.workspace_env import pipeline_env

    dvc, work = str(Path(sys.executable).parent / "dvc"), tmp_path / "repo"
    document = yaml.safe_load((REPO / "params.yaml").read_text())
    pipeline_workspace(REPO, work, {**document, "profile": "micro"})
    env = {
        **pipeline_env(tmp_path / "mlflow.db"),
        "GIT_AUTHOR_NAME": "t",
        "GIT_AUTHOR_EMAIL": "t@t",
        "GIT_COMMITTER_NAME": "t",
        "GIT_COMMITTER_EMAIL": "t@t",
    }
    for command in (["git", "add", "-A"], ["git", "commit", "-qm", "micro"]):
        subprocess.run(command, cwd=work, env=env, check=True, capture_output=True)

    def exp_run(setting: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [dvc, "exp", "run", "-S", setting, "params"], cwd=work, env=env, capture_output=True, text=True
        )

    refused = exp_run("nav.episodes_per_house=4")
    assert refused.returncode != 0
    assert "nav.episodes_per_house is 4 (committed: 20), but profile micro sets " in refused.stdout + refused.stderr
    subprocess.run(["git", "checkout", "params.yaml"], cwd=work, env=env, check=True, capture_output=True)
    taken = exp_run("profiles.micro.nav.episodes_per_house=4")
    assert taken.returncode == 0, taken.stdout + taken.stderr
    assert yaml.safe_load((work / "data" / "params.yaml").read_text())["nav"]["episodes_per_house"] == 4


def test_a_key_twice_an_infinite_value_or_a_profile_by_set_is_refused_naming_it(tmp_path):
    text = (REPO / "params.yaml").read_text()
    twice = tmp_path / "twice.yaml"
    twice.write_text(text.replace("  success_radius_m: 0.5", "  success_radius_m: 0.5\n  success_radius_m: 90.0", 1))
    line = text[: text.index("  success_radius_m: 0.5")].count("\n") + 2  # the second one, 1-based
    with pytest.raises(
        ParamsError, match=rf"twice\.yaml: not valid YAML: key 'success_radius_m' appears twice .*line {line},"
    ):
        load_params(twice)
    with pytest.raises(ParamsError, match=r"nav\.success_radius_m: Input should be a finite number"):
        load_params(REPO / "params.yaml", "micro", ["nav.success_radius_m=.inf"])
    with pytest.raises(ParamsError, match=r"--set profile=paper: the profile is chosen by --profile"):
        load_params(REPO / "params.yaml", "micro", ["profile=paper"])
