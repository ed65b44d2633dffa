import json
import os

import cv2
import pytest

from ptm.cli import main
from ptm.sim.house import load_house
from tests.conftest import REPO, micro_cli


@pytest.fixture()
def data_dir(micro_world):
    return micro_world["root"]


def test_show_env_writes_a_top_down_picture(data_dir, tmp_path, capsys):
    out = tmp_path / "env.png"
    code = main(
        [
            "show",
            "env",
            *micro_cli(data_dir),
            "--out",
            str(out),
        ]
    )
    assert code == 0 and capsys.readouterr().out.strip() == str(out)
    image = cv2.imread(str(out))
    assert image.shape[0] > 300 and image.shape[1] > 300
    crimson = (image[:, :, 2] > 180) & (image[:, :, 1] < 60) & (image[:, :, 0] < 90)
    assert crimson.sum() > 200, "the exploration trajectory is drawn"


def test_show_pano_writes_panorama_and_views(data_dir, tmp_path):
    out = tmp_path / "pano.png"
    assert (
        main(
            [
                "show",
                "pano",
                *micro_cli(data_dir),
                "--out",
                str(out),
                "--theta-deg",
                "45",
            ]
        )
        == 0
    )
    image = cv2.imread(str(out))
    assert image.shape[1] > 800 and image.std() > 20


def test_bench_render_reports_ratios_from_one_run(capsys):
    assert (
        main(
            [
                "bench",
                "render",
                "--params",
                str(REPO / "params.yaml"),
                "--profile",
                "micro",
                "--json",
                "--panoramas",
                "24",
            ]
        )
        == 0
    )
    result = json.loads(capsys.readouterr().out)
    for key in (
        "panoramas_per_s",
        "raw_views_per_s",
        "views_per_panorama",
        "overhead_ratio",
        "pool_speedup",
        "bytes_per_panorama",
    ):
        assert result[key] > 0, key
    assert result["views_per_panorama"] == 4
    assert result["overhead_ratio"] == pytest.approx(
        result["panoramas_per_s_one_worker"] * 4 / result["raw_views_per_s"]
    )


def test_bad_params_exit_with_a_clear_message(tmp_path, capsys):
    assert (
        main(
            [
                "envs",
                *micro_cli(tmp_path),
                "--set",
                "world.agent_radius_m=-1",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "params.yaml: world.agent_radius_m" in err and "greater than 0" in err


def test_render_without_envs_says_what_to_run(tmp_path, capsys):
    assert main(["render", "--params", str(REPO / "params.yaml"), "--profile", "micro", "--data", str(tmp_path)]) == 2
    assert "run `ptm envs`" in capsys.readouterr().err


def test_envs_mesh_import_via_cli(tmp_path, capsys):
    from tests.test_world import _room_mesh

    base = ["envs", "--params", str(REPO / "params.yaml"), "--profile", "micro", "--data", str(tmp_path)]
    assert main(base + ["--mesh", str(tmp_path / "missing.obj")]) == 2
    assert "missing.obj: no such mesh file" in capsys.readouterr().err
    _room_mesh(tmp_path / "flat.obj")
    assert main(base + ["--mesh", str(tmp_path / "flat.obj"), "--name", "flat", "--floor-z", "0"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["imported"] == "flat" and summary["regions_at_agent_radius"] == 1
    index = json.loads((tmp_path / "envs" / "index.json").read_text())
    assert index["meshes"] == ["flat"] and index["splits"] == {"train": [], "test": ["flat"]}


@pytest.mark.slow  # worker processes, a server or a sweep: not in the fast loop
def test_an_imported_y_up_mesh_renders_and_explores_in_its_own_data_dir(tmp_path, capsys, monkeypatch):
    import trimesh

    from tests.test_world import _room_mesh

    monkeypatch.chdir(tmp_path)
    _room_mesh(tmp_path / "z_up.obj")
    mesh = trimesh.load(tmp_path / "z_up.obj", force="mesh", process=False)
    mesh.vertices = mesh.vertices[:, [0, 2, 1]] * [1.0, 1.0, -1.0]  # (x, y, z) -> (x, z, -y): y up
    mesh.export(tmp_path / "y_up.obj")
    base = ["--params", str(REPO / "params.yaml"), "--profile", "micro", "--data", str(tmp_path / "data")]
    assert (
        main(["envs", *base, "--mesh", str(tmp_path / "y_up.obj"), "--name", "room", "--up", "y", "--floor-z", "0"])
        == 0
    )
    imported = json.loads(capsys.readouterr().out)
    assert imported["regions_at_agent_radius"] == 1 and 12 < imported["free_m2"] < 24
    spec, grid = load_house(tmp_path / "data" / "envs", "room")
    assert spec["footprint"] == pytest.approx([0.0, 0.0, 6.0, 4.0], abs=0.06)  # 6 x 4 m on the floor, as z-up
    assert grid.is_navigable(1.5, 2.0) and not grid.is_navigable(3.0, 1.0)  # the partition wall stands
    assert main(["render", *base]) == 0
    rendered = json.loads(capsys.readouterr().out)
    assert (tmp_path / "data" / "obs" / "room" / "index.json").is_file(), rendered
    assert main(["explore", *base]) == 0
    explored = json.loads(capsys.readouterr().out)
    assert explored["houses"] == 1 and explored["exploration_steps"] > 0


@pytest.mark.parametrize("quiet", [False, True])
def test_evaluation_shows_a_progress_bar_unless_quiet(data_dir, tmp_path, capsys, monkeypatch, quiet):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("PTM_NO_PROGRESS", raising=False)
    argv = [
        "evaluate",
        "table5",
        *micro_cli(data_dir),
        "--no-mlflow",
        "--set",
        "components=oracle",
    ]
    assert main(argv + (["--quiet"] if quiet else [])) == 0
    err = capsys.readouterr().err
    assert ("table5" in err and "rollout" in err and "100%" in err) != quiet, err
    assert "PTM_NO_PROGRESS" not in os.environ  # --quiet holds for the verb only


def test_evaluate_prints_json_records_and_writes_metrics_beside_its_data(
    micro, data_dir, tmp_path, capsys, monkeypatch
):
    work, other = tmp_path / "work", tmp_path / "other"
    work.mkdir()
    other.mkdir()
    (other / "data").symlink_to(data_dir)  # a user checking other houses from the pipeline's folder
    monkeypatch.chdir(work)
    assert (
        main(
            [
                "evaluate",
                "figure5",
                *micro_cli(other / "data"),
                "--json",
                "--no-mlflow",
                "--set",
                "components=oracle",
            ]
        )
        == 0
    )
    records = json.loads(capsys.readouterr().out)
    assert {record["method"] for record in records} == {"ptm", "sptm", "sptm_sparse"}
    assert {record["label"] for record in records} == {"Ours", "SPTM", "SPTM p_sparsify=0.2"}
    sptm = [record for record in records if record["method"] == "sptm"]
    assert all(record["vertices_mean"] == -(-record["length"] // 4) for record in sptm)
    ours = [record for record in records if record["method"] == "ptm"]
    counts = {record["length"]: record["vertices_mean"] for record in ours}
    middle, longest = micro.explore.lengths[1], micro.explore.lengths[2]
    assert counts[longest] <= 1.3 * counts[middle], counts  # saturates
    assert min(record["coverage_pct"] for record in ours if record["length"] >= middle) >= 90, ours  # and covers
    assert list(work.iterdir()) == []  # the working folder's metrics/ and results/ (the pipeline's) are untouched
    metrics = json.loads((other / "metrics" / "figure5.json").read_text())
    assert metrics["figure5"]["sptm"]["vertices_mean"]["300"] == 75  # <experiment>.<method id>.<metric>.<setting>
    assert (other / "results" / "figure5.png").stat().st_size > 1000
    chosen = tmp_path / "chosen"
    assert (
        main(
            [
                "evaluate",
                "figure5",
                "--params",
                str(REPO / "params.yaml"),
                "--profile",
                "micro",
                "--quiet",
                "--data",
                str(other / "data"),
                "--no-mlflow",
                "--set",
                "components=oracle",
                "--outputs",
                str(chosen),
            ]
        )
        == 0
    )
    assert (chosen / "metrics" / "figure5.json").read_bytes() == (other / "metrics" / "figure5.json").read_bytes()


def test_paper_numbers_match_by_setting_only(data_dir, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = [
        *micro_cli(data_dir),
        "--json",
        "--no-mlflow",
        "--set",
        "components=oracle",
    ]
    assert main(["evaluate", "table5", *argv]) == 0
    table5 = {
        (row["method"], row["distance_m"]): row["paper_success_pct"] for row in json.loads(capsys.readouterr().out)
    }
    assert table5[("c", 3.0)] == 82.8 and table5[("c_no_hint", 0.5)] == 98.0  # same distances as the paper's
    assert main(["evaluate", "table4", *argv]) == 0
    table4 = json.loads(capsys.readouterr().out)
    assert {row["length"] for row in table4} == {100, 200, 300}
    assert all(row["paper_accuracy_pct"] is None for row in table4)  # micro's lengths are not the paper's


def test_a_bad_experiment_file_is_a_one_line_error_naming_file_and_key(data_dir, tmp_path, capsys):
    cases = {
        "title: a\ntitle: b": "not valid YAML: key 'title' appears twice in one mapping",
        "evaluator: navigatoin": "evaluator: Input tag 'navigatoin' found using 'evaluator' does not match any",
        "methods:\n  - {id: p, label: P, builder: ptm}\nradii_m: [0.5]": "radii_m: unknown field",  # Table 2's
        "methods:\n  - {id: sptm, label: SPTM, builder: sptm, shortcutt: 0.9}": "methods[0].shortcutt: unknown field",
        "methods:\n  - {id: c, label: C, builder: c}": "methods[0].builder: navigation takes ptm or sptm",
        "methods:\n  - {id: p, label: P, builder: ptm, oracles: [c, r], l_of_learned_c: true}": (
            "methods[0].l_of_learned_c: needs `l` among its oracles"
        ),
    }
    base = (REPO / "experiments" / "table1.yaml").read_text()
    for number, (change, expected) in enumerate(cases.items()):
        key = change.split(":")[0]
        kept = [line for line in base.splitlines() if not line.startswith(key) and not line.startswith("  - ")]
        path = tmp_path / f"bad{number}.yaml"
        path.write_text("\n".join(kept) + "\n" + change + "\n")
        assert (
            main(
                [
                    "evaluate",
                    str(path),
                    *micro_cli(data_dir),
                    "--no-mlflow",
                ]
            )
            == 2
        )
        error = capsys.readouterr().err.strip()
        assert error.count("\n") == 0 and str(path) in error and expected in error, error
    assert main(["evaluate", "table9", "--params", str(REPO / "params.yaml"), "--data", str(data_dir)]) == 2
    assert (
        "table9.yaml: no such experiment (known: ablation, c_vision, figure4, figure5, mesh_navigation, table1"
        in capsys.readouterr().err
    )
    localization = (
        (REPO / "experiments" / "table4.yaml").read_text().replace("builder: ptm}", "builder: ptm, oracles: [l]}", 1)
    )
    path = tmp_path / "handed.yaml"
    path.write_text(localization)
    assert (
        main(
            [
                "evaluate",
                str(path),
                *micro_cli(data_dir),
                "--no-mlflow",
            ]
        )
        == 2
    )
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0 and "oracles: only the navigation evaluator" in error and str(path) in error, error


def test_learned_components_without_trained_networks_are_a_one_line_error(micro_world, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    data = tmp_path / "data"
    data.mkdir()
    for name in ("envs", "obs", "explore", "truth", "calibration"):
        (data / name).symlink_to(micro_world["root"] / name)
    assert (
        main(
            [
                "evaluate",
                "table4",
                *micro_cli(data),
                "--no-mlflow",
            ]
        )
        == 2
    )
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0 and "models/c/weights.pt: no such checkpoint (run `ptm train c`)" in error


def test_show_map_draws_both_maps_and_saves_them(micro, data_dir, tmp_path):
    out = tmp_path / "map.png"
    assert (
        main(
            [
                "show",
                "map",
                *micro_cli(data_dir),
                "--out",
                str(out),
                "--set",
                "components=oracle",
            ]
        )
        == 0
    )
    assert cv2.imread(str(out)).shape[1] > 1000
    from ptm.memory.map_io import load_map

    sptm = load_map(tmp_path / "map-sptm.json")
    ptm = load_map(tmp_path / "map-ptm.json")
    assert len(sptm) == 75 and 1 <= len(ptm) < 300
    camera = micro.camera
    assert sptm.observations[0].panorama.shape == (camera.view_size, camera.view_size, 3)  # the narrow view
    assert ptm.observations[ptm.vertices[0]].panorama.shape == (camera.pano_height, camera.pano_width, 3)


def test_bench_build_map_reports_its_numbers(capsys):
    assert (
        main(
            [
                "bench",
                "build-map",
                "--params",
                str(REPO / "params.yaml"),
                "--profile",
                "micro",
                "--json",
                "--steps",
                "120",
            ]
        )
        == 0
    )
    result = json.loads(capsys.readouterr().out)
    assert result["sptm_vertices"] == 30 and 1 <= result["vertices"] < 120 and result["seconds"] > 0


@pytest.mark.slow  # worker processes, a server or a sweep: not in the fast loop
def test_bench_evaluate_times_each_experiment_in_one_run(data_dir, capsys):
    assert (
        main(
            [
                "bench",
                "evaluate",
                "--params",
                str(REPO / "params.yaml"),
                "--profile",
                "micro",
                "--json",
                "--data",
                str(data_dir),
                "--set",
                "components=oracle",
                "--only",
                "table1,table5",
            ]
        )
        == 0
    )
    result = json.loads(capsys.readouterr().out)
    assert set(result["seconds"]) == {"table1", "table5"} and all(value > 0 for value in result["seconds"].values())
    assert result["total_seconds"] == pytest.approx(sum(result["seconds"].values()), abs=0.02)
    assert result["navigation_steps_per_s"] > 0 and result["components"] == "oracle"


def test_bench_evaluate_times_every_experiment_but_the_swept_ones_by_default():
    from ptm.bench.evaluate import benched_experiments

    names = [spec.name for spec in benched_experiments(REPO / "experiments")]
    assert {"table1", "table2", "table3", "table4", "table5", "figure4", "figure5", "mesh_navigation"} <= set(names)
    assert "table1_swept" not in names


def test_an_experiment_runs_on_an_imported_mesh_scene(micro, micro_world, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert (
        main(
            [
                "evaluate",
                "mesh_navigation",
                *micro_cli(micro_world["root"]),
                "--json",
                "--no-mlflow",
                "--set",
                "components=oracle",
            ]
        )
        == 0
    )
    rows = json.loads(capsys.readouterr().out)
    assert {row["method"] for row in rows} == {"ptm", "sptm"}
    assert all(row["episodes"] == micro.nav.episodes_per_house for row in rows)  # one house: the apartment
    assert max(row["success_pct"] for row in rows) > 0 and all(row["coverage_pct"] > 0 for row in rows)


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--workers", "0"], "argument --workers: expected an integer of at least 1, got 0"),
        (["--workers", "two"], "argument --workers: expected an integer of at least 1, got 'two'"),
        (["--storage", "notaurl"], "argument --storage: 'notaurl' is neither a SQLAlchemy URL"),
        (["--storage", "sqlite:////no/such/folder/x.db"], "folder /no/such/folder does not exist"),
        (["--storage", "/no/such/folder/study.log"], "journal '/no/such/folder/study.log': folder /no/such/folder"),
        (["--tracking-uri", "::bad::"], "argument --tracking-uri: '::bad::' is not a tracking URI"),
        (["--tracking-uri", "sqlite:////no/such/folder/m.db"], "tracking URI 'sqlite:////no/such/folder/m.db': folder"),
    ],
)
def test_bad_sweep_flags_are_one_line_errors_and_leave_nothing_behind(tmp_path, capsys, monkeypatch, flags, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exited:
        main(
            [
                "sweep",
                str(REPO / "sweeps" / "pipeline.yaml"),
                "--params",
                str(REPO / "params.yaml"),
                "--data",
                str(tmp_path / "data"),
                *flags,
            ]
        )
    assert exited.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert message in error[-1]
    assert list(tmp_path.iterdir()) == []  # no mlruns/, no mlflow.db, no study


def test_a_sweep_naming_an_unknown_method_names_the_file_and_the_methods(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = (REPO / "sweeps" / "pipeline.yaml").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text("\n".join("method: nobody" if line.startswith("method:") else line for line in spec.splitlines()))
    assert main(["sweep", str(bad), "--params", str(REPO / "params.yaml"), "--data", str(tmp_path / "data")]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith(f"ptm: error: {bad}: method: ") and "no method 'nobody' (have [" in error
    assert sorted(path.name for path in tmp_path.iterdir()) == ["bad.yaml"]


def test_a_study_without_a_completed_trial_says_so():
    import optuna

    from ptm.sweeps.run import best_trial
    from ptm.sweeps.spec import load_sweep

    study = optuna.create_study(study_name="empty", storage=optuna.storages.InMemoryStorage())
    study.tell(study.ask(), state=optuna.trial.TrialState.FAIL)
    with pytest.raises(ValueError, match=r"study empty: none of its 1 trials completed \(states: FAIL\)"):
        best_trial(study, load_sweep(REPO / "sweeps" / "pipeline.yaml"))


@pytest.mark.parametrize(
    "argv, message",
    [
        (["envs", "--mesh", "flat.obj", "--name", "../escape"], "argument --name: '../escape': expected letters"),
        (["envs", "--mesh", "flat.obj", "--name", "a/b"], "argument --name: 'a/b': expected letters"),
        (["show", "env", "--house", ".."], "argument --house: '..': expected letters"),
    ],
)
def test_house_names_cannot_leave_the_data_folder(tmp_path, capsys, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exited:
        main([*argv, "--params", str(REPO / "params.yaml"), "--data", str(tmp_path / "data")])
    assert exited.value.code == 2 and message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_a_mesh_whose_file_name_is_no_house_name_asks_for_one(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    mesh = tmp_path / "my flat.obj"
    mesh.write_text("v 0 0 0\n")
    assert (
        main(["envs", "--mesh", str(mesh), "--params", str(REPO / "params.yaml"), "--data", str(tmp_path / "data")])
        == 2
    )
    error = capsys.readouterr().err
    assert "house name 'my flat' (the file's stem)" in error and "give one with --name" in error
    assert not (tmp_path / "data").exists()
