"""The verbs that read trained networks and data: an experiment, the report, preview pictures."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ptm.cli.arguments import at_least_one, folder_arg, house_name_arg
from ptm.cli.output import data_dirs, emit, outputs_dir, paper_beside
from ptm.cli.verb import Verb
from ptm.config import Params
from ptm.io import write_json_atomic
from ptm.progress import quiet


def _evaluate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "experiment",
        help="a name from experiments/ (table1 ... table5, figure4, figure5) or the path of an experiment YAML",
    )
    parser.add_argument(
        "--experiments", type=Path, default=None, help="experiments folder (default: experiments/ beside --params)"
    )
    parser.add_argument("--json", action="store_true", help="print the table as JSON records")
    parser.add_argument(
        "--workers",
        type=at_least_one,
        default=None,
        help="processes, one house each (default: one per core; the rows do not depend on it)",
    )


def run_evaluate(args: argparse.Namespace, params: Params) -> str | None:
    """Run one experiment (`experiments/<name>.yaml` or a YAML path); write metrics/<name>.json,
    results/<name>.csv and its figures; log the run to MLflow."""
    from ptm.experiments.registry import evaluate
    from ptm.experiments.spec import experiments_dir, find_experiment
    from ptm.io import atomic_path, write_png_atomic
    from ptm.parallel import cpu_workers

    spec = find_experiment(args.experiment, args.experiments or experiments_dir(args.params))
    result = evaluate(
        spec, params, args.data, paper_beside(args), progress=not quiet(), workers=args.workers or cpu_workers()
    )
    write_json_atomic(outputs_dir(args, "metrics") / f"{spec.name}.json", result.metrics())
    with atomic_path(outputs_dir(args, "results") / f"{spec.name}.csv") as tmp:
        result.table.to_csv(tmp, index=False)
    for name, figure in result.figures.items():
        write_png_atomic(figure, outputs_dir(args, "results") / name)
    if not args.no_mlflow:
        from ptm.experiments.result_run import log_result

        log_result(result, params, args.data)
    print(result.table.to_json(orient="records", indent=1) if args.json else result.table.to_string(index=False))
    return spec.name


def _report_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=folder_arg, default=Path("reports"), help="folder (default: reports/)")


def run_report(args: argparse.Namespace, params: Params) -> str | None:
    """Write reports/report.md and reports/report.html from the MLflow store alone."""
    from ptm.report.build import write_report
    from ptm.report.differences import choices_path

    written = write_report(params.profile, paper_beside(args), args.out, choices=choices_path(args.params))
    return emit(written, "report", args, params, (Path(written["markdown"]), Path(written["html"])))


def _show_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("what", choices=["env", "pano", "map"])
    parser.add_argument("--house", default=None, type=house_name_arg, help="house name (default: the first)")
    parser.add_argument("--out", type=Path, default=None, help="PNG path (default: outputs/<what>-<house>.png)")
    parser.add_argument("--x", type=float, default=None, help="pano: position x (default: an open spot)")
    parser.add_argument("--y", type=float, default=None, help="pano: position y")
    parser.add_argument("--theta-deg", type=float, default=0.0, help="pano: heading in degrees")
    parser.add_argument("--sequence", type=int, default=0, help="map: exploration sequence")
    parser.add_argument("--length", type=int, default=None, help="map: exploration steps (default: the longest)")


def run_show(args: argparse.Namespace, params: Params) -> str | None:
    """Preview pictures: `env` (house from above), `pano` (panorama and views) or `map` (PTM beside SPTM)."""
    import pandas as pd

    from ptm.sim.house import all_houses
    from ptm.viz.show import show_env, show_pano

    dirs = data_dirs(args)
    house = args.house or (all_houses(args.data)[-1] if args.what == "map" else all_houses(args.data)[0])
    out = args.out or Path("outputs") / f"{args.what}-{house}.png"
    if args.what == "map":
        from ptm.experiments.maps import show_map

        written = show_map(params, args.data, house, out, args.sequence, args.length)
    elif args.what == "env":
        path = dirs["explore"] / house / "exploration.parquet"
        trajectory = None
        if path.is_file():
            frame = pd.read_parquet(path)
            trajectory = frame[frame["sequence"] == frame["sequence"].min()]
        written = show_env(params, dirs["envs"], house, out, trajectory)
    else:
        written = show_pano(params, dirs["envs"], house, out, args.x, args.y, math.radians(args.theta_deg))
    print(written)
    return None


VERBS = (
    Verb(
        "evaluate",
        "run an experiment: a paper table or figure",
        """Runs one experiment (`experiments/<name>.yaml`: Tables 1-5, Figures 4-5 and ours) with the selected
        components: one row per method id and setting, its display label, and the paper's number for that
        setting; logged as one MLflow run. Houses run in worker processes, one per core by default; the rows are
        the same for any number. With learned networks, what one experiment computed another reads (L and R
        between exploration steps, whole groups of navigation episodes: `parallel.reuse`; the same rows either
        way). With `--set components=oracle --outputs oracle` every network is handed to its oracle, PTM's and
        SPTM's alike (the pipeline's `evaluate_oracle@<table>`).

        Writes `metrics/<name>.json`, `results/<name>.csv` and its figures, `mlflow.db`, `data/cache/`.""",
        _evaluate_arguments,
        run_evaluate,
    ),
    Verb(
        "report",
        "write the report from MLflow (md + html)",
        """Reads MLflow alone and writes the report: per table the paper's value, ours, ours over the paper's, a
        95% bootstrap interval and n, oracle and learned runs side by side (a cell on fewer units than its
        experiment's `min_units` reads not measured); curves with our 95% band and the paper's values dashed; the
        paper's claims marked holds / does not hold / not measured from the intervals; maps, training curves,
        where we differ, and provenance (commit, profile, run ids, model versions).

        Writes `reports/report.{md,html}`, `reports/report-figures/`.""",
        _report_arguments,
        run_report,
    ),
    Verb(
        "show",
        "write a preview PNG",
        """`env`: a house from above with an exploration trajectory; `pano`: a panorama with its four 120-degree
        views and SPTM's narrow view; `map`: PTM's and SPTM's maps side by side over the house (Figure 4), also
        saved as JSON + npz.

        Writes `outputs/<what>-<house>.png` (or `--out`).""",
        _show_arguments,
        run_show,
    ),
)
