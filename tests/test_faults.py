"""Runs that the machine refuses: a data folder that is a file, a disk with no room left."""

import resource
import shutil
import signal
import subprocess
import sys

import pytest

from ptm.cli import main
from tests.conftest import micro_cli


def test_a_data_folder_that_is_a_file_is_one_line_naming_it(tmp_path, capsys):
    afile = tmp_path / "data"
    afile.write_text("not a folder")
    with pytest.raises(SystemExit) as stopped:
        main(["envs", "--profile", "micro", "--data", str(afile)])
    assert stopped.value.code == 2
    assert f"argument --data: {afile}: is a file, expected a folder" in capsys.readouterr().err
    assert afile.read_text() == "not a folder"


def _no_room() -> None:
    """In the child: any write past 2 kB fails with EFBIG, as a full disk fails one with ENOSPC."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000))


@pytest.mark.slow  # worker processes, a server or a sweep: not in the fast loop
def test_a_disk_without_room_is_one_line_and_a_rerun_resumes_to_the_same_bytes(micro_world, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(micro_world["envs"], data / "envs")
    command = [
        sys.executable,
        "-m",
        "ptm.cli",
        "truth",
        *micro_cli(data),
        "--workers",
        "2",
        "--quiet",
    ]
    refused = subprocess.run(command, preexec_fn=_no_room, capture_output=True, text=True)
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    last = refused.stderr.strip().splitlines()[-1]
    assert last.startswith(f"ptm: error: cannot write {data / 'truth'}/") and "File too large" in last
    assert not list((data / "truth").glob(".*.tmp"))  # no half-written file left behind
    subprocess.run(command, capture_output=True, check=True)
    built = sorted(path.name for path in (micro_world["root"] / "truth").glob("*.npz"))
    assert sorted(path.name for path in (data / "truth").glob("*.npz")) == built
    for name in built:
        assert (data / "truth" / name).read_bytes() == (micro_world["root"] / "truth" / name).read_bytes()


def _files(root):
    return {
        str(path.relative_to(root)): (path.stat().st_mtime_ns, path.stat().st_ino)
        for path in sorted(root.rglob("*"))
        if path.is_file()
    }


def test_the_data_stages_leave_a_complete_data_folder_untouched(micro_world, tmp_path, capsys):
    """A second run of envs, render, truth and explore writes nothing under the data folder (not even the
    same bytes again), so a read-only copy of a complete one can be run on."""
    data = tmp_path / "data"
    for stage in ("envs", "obs", "truth", "explore"):
        shutil.copytree(micro_world["root"] / stage, data / stage)
    before = _files(data)
    for verb in ("envs", "render", "truth", "explore"):
        assert (
            main(
                [
                    verb,
                    *micro_cli(data),
                    "--quiet",
                    "--outputs",
                    str(tmp_path / "outputs"),
                ]
            )
            == 0
        )
    capsys.readouterr()
    assert _files(data) == before


def test_a_bug_keeps_its_traceback_while_bad_input_is_one_line(monkeypatch, tmp_path, capsys):
    """The CLI turns PtmError (bad params, files, flags) into one line and exit 2; a ValueError of its own
    making is a bug and reaches the caller with its traceback."""
    import ptm.sim.envs

    assert main(["envs", "--profile", "micro", "--set", "world.min_rooms=zero", "--data", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("ptm: error:")

    def broken(*args, **kwargs):
        raise ValueError("a slip in the code")

    monkeypatch.setattr(ptm.sim.envs, "generate_envs", broken)
    with pytest.raises(ValueError, match="a slip in the code"):
        main(["envs", "--profile", "micro", "--data", str(tmp_path)])


def test_verbose_prints_the_info_lines(tmp_path):
    command = [
        sys.executable,
        "-m",
        "ptm.cli",
        "envs",
        *micro_cli(tmp_path / "data"),
        "--quiet",
        "--no-mlflow",
    ]
    plain = subprocess.run(command, capture_output=True, text=True, check=True)
    verbose = subprocess.run(command + ["--verbose"], capture_output=True, text=True, check=True)
    line = f"INFO ptm: envs: summary written to {tmp_path / 'metrics' / 'envs.json'}"
    assert line in verbose.stderr and "INFO" not in plain.stderr
