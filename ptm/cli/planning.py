"""The verbs about the run itself: the params as a profile resolves them, and a profile's plan."""

from __future__ import annotations

import argparse
import json
import logging
import subprocess
from pathlib import Path

from ptm.cli.arguments import at_least_one, positive_number
from ptm.cli.verb import Verb
from ptm.config import Params, load_params

LOG = logging.getLogger("ptm")


def _params_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=None, help="write them to this file (default: print them)")


def committed_text(path: Path) -> str | None:
    """The file as the checkout's last commit holds it (None outside git, or for a file it does not hold)."""
    path = Path(path).resolve()
    done = subprocess.run(
        ["git", "-C", str(path.parent), "show", f"HEAD:./{path.name}"], capture_output=True, text=True
    )
    return done.stdout if done.returncode == 0 else None


def run_params(args: argparse.Namespace, params: Params) -> str | None:
    """Write the resolved params (profile and --set applied) to --out, or print them; refuse an edit of a base key
    that the profile sets (it would do nothing)."""
    from ptm.config import ParamsError, resolved_text, shadowed_edits
    from ptm.io import write_bytes_atomic

    committed = committed_text(args.params)
    if committed is not None:
        shadowed = shadowed_edits(Path(args.params).read_text(), committed, params.profile, str(args.params))
        if shadowed:
            raise ParamsError("\n".join(shadowed))
    text = resolved_text(params)
    if args.out is None:
        print(text, end="")
        return None
    write_bytes_atomic(args.out, text.encode())
    LOG.info("params: profile %s resolved into %s", params.profile, args.out)
    return None


def _plan_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--measured",
        nargs="+",
        default=["."],
        help="measured runs' roots, each with data/params.yaml and metrics/timings (default: this pipeline's); "
        "two or more of different sizes split each stage's fixed cost from its per-work cost",
    )
    parser.add_argument("--cpus", type=at_least_one, default=2, help="CPUs (Ray's, or this machine's) to plan for")
    parser.add_argument("--gpus", type=int, default=0, help="GPUs for the training stages")
    parser.add_argument(
        "--gpu-speedup", type=positive_number, default=None, help="a training stage's speed-up on a GPU (above 0)"
    )
    parser.add_argument("--experiments", type=Path, default=None, help="experiments folder (default: beside --params)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run_plan(args: argparse.Namespace, params: Params) -> str | None:
    """Each stage's work, bytes, CPU-seconds and wall time under the profile, scaled from a measured run."""
    import pandas as pd

    from ptm.experiments.spec import experiments_dir
    from ptm.plan.predict import MeasuredRun, plan_stages, plan_table
    from ptm.plan.timings import read_timings
    from ptm.plan.work import profile_work

    experiments = args.experiments or experiments_dir(args.params)
    sweeps = Path(args.params).resolve().parent / "sweeps"
    runs = []
    for root in map(Path, args.measured):
        measured_params = load_params(root / "data" / "params.yaml")
        work = {stage.stage: stage for stage in profile_work(measured_params, experiments, sweeps)}
        runs.append(MeasuredRun(measured_params, work, read_timings(root / "metrics"), root / "data"))
    plans = plan_stages(profile_work(params, experiments, sweeps), runs, params, args.cpus, args.gpus, args.gpu_speedup)
    rows = plan_table(plans)
    if args.json:
        measured = [run.params.profile for run in runs]
        print(json.dumps({"profile": params.profile, "measured": measured, "cpus": args.cpus, "stages": rows}))
        return None
    measured_text = ", ".join(f"{run.params.profile} ({run.data_dir.parent})" for run in runs)
    print(f"plan for profile {params.profile} on {args.cpus} CPUs, from the measured runs {measured_text}")
    print(pd.DataFrame(rows).to_string(index=False, na_rep=""))
    return None


VERBS = (
    Verb(
        "params",
        "the params as resolved for one profile (DVC's record of what each stage read)",
        """Writes the params as the profile and every `--set` resolve them. The pipeline's first stage writes
        them to `data/params.yaml`, from which every stage reads its sections, so a change re-runs exactly the
        stages whose values it changes.

        Writes `--out` (the pipeline's `data/params.yaml`), or prints them.""",
        _params_arguments,
        run_params,
    ),
    Verb(
        "plan",
        "a profile's work, bytes and time per stage, scaled from a measured run",
        """Each stage's work (panoramas, steps, labels, episodes), bytes, CPU-seconds and wall time on N CPUs
        under a profile, scaled from a measured run's `metrics/timings/` (every stage writes its time there;
        `--measured ROOT` picks the run; `ptm bench slice --fraction F --out ROOT` makes one: the profile's
        pipeline on a share F of its counts, at its sizes).

        Prints a table, or one JSON object with `--json`.""",
        _plan_arguments,
        run_plan,
    ),
)
