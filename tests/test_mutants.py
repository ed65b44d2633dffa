"""The mutation check's list stays applicable: a refactor that removes a mutant's `find` fails here, at once,
instead of stopping `python tools/mutation_check.py` when it starts."""

from __future__ import annotations

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def test_every_mutant_finds_its_code_exactly_once_and_names_tests_that_exist():
    spec = importlib.util.spec_from_file_location("mutation_check", REPO / "tools" / "mutation_check.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    mutants = module.load_mutants()  # exits naming the mutant whose `find` does not occur exactly once
    assert len(mutants) >= 100
    for mutant in mutants:
        assert mutant["find"] != mutant["replace"], mutant["id"]
        arguments = mutant["tests"]
        paths = [
            test for index, test in enumerate(arguments) if not test.startswith("-") and arguments[index - 1] != "-k"
        ]
        for test in paths:  # pytest's `-k EXPRESSION` is a filter, not a path
            path, _, name = test.partition("::")
            assert (REPO / path).is_file(), f"{mutant['id']}: no test file {path}"
            assert not name or f"def {name.split('[')[0]}(" in (REPO / path).read_text(), f"{mutant['id']}: no {test}"
