"""`ptm sweep SPEC`: an Optuna study of a method's thresholds on the validation houses."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from ptm.cli.arguments import at_least_one, storage_arg
from ptm.cli.output import emit, paper_beside
from ptm.cli.verb import Verb
from ptm.config import Params


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", type=Path, help="the study spec, e.g. sweeps/ptm_success.yaml")
    parser.add_argument(
        "--storage",
        default=None,
        type=storage_arg,
        help="any SQLAlchemy URL (postgresql://... for many machines) or a journal file (*.log); "
        "default: sqlite:///sweeps/<name>.db",
    )
    parser.add_argument(
        "--workers", type=at_least_one, default=1, help="worker processes on this machine, or Ray tasks (default 1)"
    )


def run_sweep_verb(args: argparse.Namespace, params: Params) -> str | None:
    """Run (or resume) an Optuna study on the validation houses; write sweeps/<name>/best.yaml."""
    import yaml

    from ptm.experiments.spec import SpecError, experiments_dir, find_experiment
    from ptm.progress import quiet
    from ptm.sweeps.run import SweepJob, default_storage, run_sweep
    from ptm.sweeps.spec import load_sweep
    from ptm.sweeps.study_run import log_sweep

    sweep = load_sweep(args.spec)
    experiment = find_experiment(sweep.experiment, experiments_dir(args.params))
    try:
        experiment.method(sweep.method)
    except SpecError as exc:
        raise SpecError(f"{args.spec}: method: {exc}") from None
    folder = Path(args.spec).resolve().parent
    storage = args.storage or default_storage(folder, sweep.name)
    paper = paper_beside(args)

    def run(parent: str | None):
        job = SweepJob(
            sweep, experiment, params, args.data, paper, storage, parent, os.environ.get("MLFLOW_TRACKING_URI")
        )
        return run_sweep(job, args.workers, folder, progress=not quiet())

    study = run(None) if args.no_mlflow else log_sweep(sweep, params, run)
    best = yaml.safe_load((folder / sweep.name / "best.yaml").read_text())
    states = {
        state.name: sum(trial.state == state for trial in study.trials)
        for state in {trial.state for trial in study.trials}
    }
    summary = {"study": study.study_name, "storage": storage, "trials": len(study.trials), "states": states}
    return emit({**summary, "best": best}, f"sweep-{sweep.name}", args)


VERBS = (
    Verb(
        "sweep",
        "an Optuna study of the thresholds (sweeps/*.yaml)",
        """Runs (or resumes) an Optuna study of one method's thresholds (`search:` any of `shortcut`, `sparsify`,
        `reach`, and SPTM's `local`) on the validation houses (a spec naming the test houses is refused), towards
        one or two `objectives:` (`success_pct`, `spl`, `soft_spl`, `vertices`). Storage is
        `sqlite:///sweeps/<name>.db` by default; `--workers N` runs N workers on one storage, on this machine or
        (`--backend ray`) on a Ray cluster. MLflow holds a parent run per study and a nested run per trial.

        Writes `sweeps/<name>/best.yaml` (which an experiment takes with `thresholds_from:`), `sweeps/<name>.db`,
        `metrics/sweep-<name>.json`.""",
        _arguments,
        run_sweep_verb,
    ),
)
