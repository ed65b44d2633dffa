"""Names and sizes a user types that would leave the data folder or mean nothing are refused in one line."""

import json

import pytest

from ptm.cli import main
from ptm.io import ArtifactError
from ptm.sim.house import all_houses, split_houses
from tests.conftest import REPO


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["render", "--houses", "train_000", "../../X"], "--houses: '../../X': expected letters, digits, '_' and '-'"),
        (["envs", "--mesh", "a.obj", "--split", "../up"], "--split: '../up': expected lowercase letters only"),
        (["plan", "--gpu-speedup", "-2"], "--gpu-speedup: expected a finite number above 0, got -2"),
        (["plan", "--gpu-speedup", "inf"], "--gpu-speedup: expected a finite number above 0, got inf"),
    ],
)
def test_a_path_like_name_or_a_meaningless_size_is_an_argument_error(argv, expected, tmp_path, capsys):
    with pytest.raises(SystemExit) as stopped:
        main([*argv, "--params", str(REPO / "params.yaml"), "--data", str(tmp_path)])
    assert stopped.value.code == 2
    assert expected in capsys.readouterr().err


def test_an_envs_index_naming_a_house_outside_the_data_folder_is_refused(tmp_path):
    (tmp_path / "envs").mkdir()
    index = tmp_path / "envs" / "index.json"
    index.write_text(json.dumps({"splits": {"train": ["train_000"], "test": ["../../etc"]}}))
    for read in (lambda: split_houses(tmp_path, "train"), lambda: all_houses(tmp_path)):
        with pytest.raises(ArtifactError, match=r"index\.json: splits\.test: '\.\./\.\./etc' is no house name"):
            read()
    index.write_text(json.dumps({"splits": {"train": ["train_000"], "test": ["test_000"]}}))
    assert split_houses(tmp_path, "test") == ["test_000"] and all_houses(tmp_path) == ["train_000", "test_000"]
