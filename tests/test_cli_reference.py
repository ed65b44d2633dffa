"""docs/cli.md is what the parser says, every verb and its arguments are in it, and `ptm --help` needs no torch."""

import subprocess
import sys

import pytest

from ptm.cli import VERBS, build_parser, main
from ptm.cli.reference import reference
from tests.conftest import REPO

HEAVY = ("torch", "pytorch_lightning", "scipy", "pybullet", "mlflow", "pandas", "optuna", "sqlalchemy", "skimage")


def test_docs_cli_md_is_the_generated_reference():
    written = (REPO / "docs" / "cli.md").read_text()
    assert written == reference(), "docs/cli.md is stale: run `python -m ptm.cli.reference docs/cli.md`"


def test_the_reference_names_every_verb_and_every_argument_of_the_parser():
    text = reference()
    subparsers = next(action for action in build_parser()._actions if action.dest == "verb")
    assert sorted(subparsers.choices) == sorted(verb.name for verb in VERBS)  # the table is the parser
    for name, parser in subparsers.choices.items():
        assert f"## `ptm {name}`" in text
        for action in parser._actions:
            for option in set(action.option_strings) - {"-h", "--help"}:
                assert f"`{option}" in text, f"{name} {option}"


def test_the_choices_of_train_diagnose_and_bench_come_from_their_registries(capsys):
    from ptm.cli.benchmarks import BENCHMARKS
    from ptm.cli.probes import PROBES
    from ptm.learn.train import TRAINERS

    subparsers = next(action for action in build_parser()._actions if action.dest == "verb")
    positional = {
        name: next(action for action in parser._actions if not action.option_strings and action.dest != "help")
        for name, parser in subparsers.choices.items()
        if name in ("train", "diagnose", "bench")
    }
    assert list(positional["train"].choices) == list(TRAINERS)
    assert list(positional["diagnose"].choices) == list(PROBES)
    assert list(positional["bench"].choices) == list(BENCHMARKS)
    with pytest.raises(SystemExit):
        main(["train", "nonesuch"])
    assert "invalid choice: 'nonesuch'" in capsys.readouterr().err


@pytest.mark.parametrize("verb", [None, "train", "evaluate", "diagnose", "bench", "sweep", "report"])
def test_help_imports_no_torch_nor_the_other_heavy_libraries(verb):
    """In a fresh interpreter, so that nothing an earlier test imported hides an import."""
    argv = [verb, "--help"] if verb else ["--help"]
    script = "\n".join(
        [
            "import sys",
            "from ptm.cli import main",
            "try:",
            f"    main({argv!r})",
            "except SystemExit:",
            "    pass",
            f"print(sorted({{name.split('.')[0] for name in sys.modules}} & set({HEAVY!r})))",
        ]
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=REPO, check=True)
    assert done.stdout.strip().splitlines()[-1] == "[]"
    assert "usage: ptm" in done.stdout
