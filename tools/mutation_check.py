"""The mutation check: apply each mutant of `tools/mutants.yaml` to the code, run the tests it names, restore.

A mutant is one realistic slip (a comparison flipped, a term dropped, a mean turned into a max) written
as an exact `find` -> `replace` in one file; it is killed when its tests fail. The score is the killed
share. Run from the repository root:

    python tools/mutation_check.py                 # every mutant; writes tools/mutation-score.json
    python tools/mutation_check.py --only spl_max  # one mutant (repeatable), no score file

The file under mutation is restored from memory whatever happens (a failed test run, Ctrl-C); the script
refuses to start on a file with uncommitted changes, so a crash can never leave a mutant behind
unnoticed (`git diff` shows it).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
MUTANTS = ROOT / "tools" / "mutants.yaml"
SCORE = ROOT / "tools" / "mutation-score.json"
TIMEOUT_S = 900


def load_mutants(path: Path = MUTANTS) -> list[dict]:
    """The mutant list, each checked to apply exactly once to a file that exists."""
    mutants = yaml.safe_load(path.read_text())
    seen = set()
    for mutant in mutants:
        missing = {"id", "file", "find", "replace", "tests", "why"} - set(mutant)
        if missing:
            raise SystemExit(f"{path}: mutant {mutant.get('id', '?')}: missing {sorted(missing)}")
        if mutant["id"] in seen:
            raise SystemExit(f"{path}: mutant {mutant['id']}: id used twice")
        seen.add(mutant["id"])
        text = (ROOT / mutant["file"]).read_text()
        count = text.count(mutant["find"])
        if count != 1:
            raise SystemExit(
                f"{path}: mutant {mutant['id']}: `find` occurs {count} times in {mutant['file']} "
                "(expected exactly once)"
            )
    return mutants


def _write(path: Path, text: str) -> None:
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(handle, "w") as out:
        out.write(text)
    os.replace(temporary, path)


def run_mutant(mutant: dict) -> dict:
    """Apply one mutant, run its tests, restore the file: killed when the tests fail."""
    path = ROOT / mutant["file"]
    original = path.read_text()
    started = time.monotonic()
    try:
        _write(path, original.replace(mutant["find"], mutant["replace"], 1))
        result = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *mutant["tests"]],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
        )
        outcome = "survived" if result.returncode == 0 else "killed"
        if result.returncode in (4, 5):  # usage error or no tests collected: the mutant list is wrong
            raise SystemExit(
                f"mutant {mutant['id']}: pytest exit {result.returncode} for {mutant['tests']}\n{result.stdout[-2000:]}"
            )
    except subprocess.TimeoutExpired:
        outcome = "killed"  # a mutant that hangs the tests is caught too
    finally:
        _write(path, original)
    return {
        "id": mutant["id"],
        "file": mutant["file"],
        "outcome": outcome,
        "seconds": round(time.monotonic() - started, 1),
        "tests": mutant["tests"],
        "why": mutant["why"],
    }


def _clean(files: set[str]) -> None:
    changed = subprocess.run(
        ["git", "status", "--porcelain", "--", *sorted(files)], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()
    if changed:
        raise SystemExit(f"uncommitted changes in files under mutation (commit or stash them first):\n{changed}")


def main(argv: list[str] | None = None) -> int:
    """Run the mutants; print one line each and the score."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", action="append", default=[], help="run only this mutant id (repeatable)")
    args = parser.parse_args(argv)
    mutants = load_mutants()
    if args.only:
        unknown = set(args.only) - {mutant["id"] for mutant in mutants}
        if unknown:
            raise SystemExit(f"--only: no mutant {sorted(unknown)} in {MUTANTS}")
        mutants = [mutant for mutant in mutants if mutant["id"] in args.only]
    _clean({mutant["file"] for mutant in mutants})
    results = []
    for number, mutant in enumerate(mutants, start=1):
        result = run_mutant(mutant)
        results.append(result)
        print(f"[{number}/{len(mutants)}] {result['outcome']:8s} {mutant['id']} ({result['seconds']} s)", flush=True)
    killed = sum(result["outcome"] == "killed" for result in results)
    score = {
        "mutants": len(results),
        "killed": killed,
        "score_pct": round(100.0 * killed / len(results), 1),
        "survivors": [result["id"] for result in results if result["outcome"] == "survived"],
        "results": results,
    }
    print(f"score: {killed} of {len(results)} killed ({score['score_pct']} %)")
    if not args.only:
        _write(SCORE, json.dumps(score, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
