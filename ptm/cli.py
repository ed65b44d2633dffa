"""The `ptm` command: one verb per pipeline stage, plus previews and benchmarks.

Every verb takes --params FILE, --profile NAME and repeated --set section.key=value, and --data DIR
(where artifacts land, default ./data). Stage verbs print a JSON summary and write metrics/<stage>.json.
"""

from __future__ import annotations

import argparse
import errno
import json
import logging
import math
import os
import re
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ptm.allocator import keep_freed_memory
from ptm.config import Params, ParamsError, load_params
from ptm.errors import InputError, PtmError
from ptm.experiments.spec import SpecError
from ptm.io import remove_other_dirs, write_json_atomic
from ptm.parallel import cpu_workers
from ptm.plan.timings import Timing, cpu_seconds, machine_cpus, write_timing
from ptm.profiling import profile_process, unwaited_cpu
from ptm.progress import quiet, quiet_if
from ptm.sim.house import all_houses
from ptm.tracking.runs import tracking_at

LOG = logging.getLogger("ptm")


def _common() -> argparse.ArgumentParser:
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument("--params", default="params.yaml", help="params file (default: params.yaml)")
    parent.add_argument("--profile", default=None, help="profile name (default: the file's `profile`)")
    parent.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one parameter, e.g. --set render.workers=1 (repeatable)",
    )
    parent.add_argument(
        "--backend",
        choices=["local", "ray"],
        default=None,
        help="where the work fans out: this machine's process pool or a Ray cluster (default: parallel.backend)",
    )
    parent.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDRESS",
        help="fan out on Ray (parallel.backend: ray): `auto` (this machine's cluster), HOST:PORT, or `local`",
    )
    parent.add_argument("--data", default="data", type=folder_arg, help="artifact root (default: ./data)")
    parent.add_argument("--quiet", action="store_true", help="no progress bars (as PTM_NO_PROGRESS=1 does)")
    parent.add_argument("--verbose", action="store_true", help="also print the stages' INFO log lines")
    parent.add_argument("--no-mlflow", action="store_true", help="do not log this run to MLflow")
    parent.add_argument(
        "--tracking-uri",
        default=None,
        type=tracking_uri_arg,
        help="MLflow tracking URI (default: MLFLOW_TRACKING_URI, else sqlite:///./mlflow.db)",
    )
    parent.add_argument(
        "--outputs",
        default=None,
        type=folder_arg,
        help="where metrics/ and results/ go (default: beside --data, in its parent folder: the "
        "pipeline's ./metrics and ./results for ./data)",
    )
    return parent


def backend_overrides(args: argparse.Namespace) -> list[str]:
    """The `--set`s that --backend and --ray-address stand for (an address alone means Ray)."""
    out = [f"parallel.backend={args.backend or 'ray'}"] if args.backend or args.ray_address else []
    if args.ray_address:
        if args.backend == "local":
            raise ParamsError(f"--ray-address {args.ray_address}: given with --backend local (drop one)")
        out.append(f"parallel.ray_address={json.dumps(args.ray_address)}")
    return out


def outputs_dir(args: argparse.Namespace, kind: str) -> Path:
    """`metrics` or `results` of this run: under --outputs, else beside the data folder, so a run on other data
    never replaces the pipeline's files."""
    return (args.outputs if args.outputs is not None else Path(args.data).parent) / kind


def _dirs(args: argparse.Namespace) -> dict[str, Path]:
    return {"envs": args.data / "envs", "obs": args.data / "obs", "explore": args.data / "explore"}


def _emit(
    summary: Any,
    stage: str | None = None,
    args: argparse.Namespace | None = None,
    params: Params | None = None,
    artifacts: tuple[Path, ...] = (),
) -> None:
    """Print a stage's summary, write it to metrics/<stage>.json (with `args`) and (with `params` too) log it as an
    MLflow run."""
    if stage is not None and args is not None:
        args.timed_stage = stage
        write_json_atomic(outputs_dir(args, "metrics") / f"{stage}.json", summary)
        LOG.info("%s: summary written to %s", stage, outputs_dir(args, "metrics") / f"{stage}.json")
    logged = (args, params) if args is not None and params is not None else None
    if logged is not None and not logged[0].no_mlflow:
        from ptm.tracking.runs import log_summary

        LOG.info("%s: logged as MLflow run %s", stage, log_summary(stage or "", logged[1], summary, artifacts))
    print(json.dumps(summary, indent=1, sort_keys=True))


def _paper(args: argparse.Namespace) -> Any:
    """`reports/paper.yaml` beside the params file."""
    from ptm.experiments.paper import load_paper, paper_path

    return load_paper(paper_path(args.params))


def cmd_envs(args: argparse.Namespace, params: Params) -> None:
    """Generate the profile's houses, or import one mesh with --mesh."""
    from ptm.sim.envs import add_mesh_house, generate_envs

    dirs = _dirs(args)
    if args.mesh is not None:
        name = args.name or args.mesh.stem
        if not HOUSE_NAME.fullmatch(name):
            raise InputError(
                f"{args.mesh}: house name {name!r} (the file's stem): expected letters, digits, '_' and "
                "'-' only (give one with --name)"
            )
        spec = add_mesh_house(params, dirs["envs"], args.mesh, name, args.split, args.floor_z, args.up)
        _emit({"imported": spec["name"], **spec["occupancy"]})
        return
    index = generate_envs(params, dirs["envs"], base_dir=Path(args.params).resolve().parent)
    houses = index["houses"]
    _emit(
        {
            "profile": params.profile,
            "houses": len(houses),
            "meshes": index.get("meshes", []),
            "mean_navigable_m2": sum(house["navigable_m2"] for house in houses) / len(houses),
            "min_free_m2": min(house["free_m2"] for house in houses),
            "regions_at_agent_radius": max(house["regions_at_agent_radius"] for house in houses),
        },
        "envs",
        args,
        params,
    )


def cmd_render(args: argparse.Namespace, params: Params) -> None:
    """Render every house's observation store (resumes; re-renders damaged chunks)."""
    from ptm.data.render import render_houses

    dirs = _dirs(args)
    houses = args.houses or all_houses(args.data)
    if not args.houses:
        remove_other_dirs(dirs["obs"], houses)
    summary = render_houses(params, dirs["envs"], dirs["obs"], houses, workers=args.workers)
    summary.update(profile=params.profile, renderer=params.camera.renderer)
    summary.pop("seconds")
    summary.pop("panoramas_per_s")
    _emit(summary, "render", args, params)


def cmd_explore(args: argparse.Namespace, params: Params) -> None:
    """Exploration sequences and expert trajectories for every house."""
    from ptm.data.explore import explore_houses

    dirs = _dirs(args)
    houses = args.houses or all_houses(args.data)
    if not args.houses:
        remove_other_dirs(dirs["explore"], houses)
    results = explore_houses(params, dirs["envs"], dirs["explore"], houses)
    rates = [result["trajectory_success"] for result in results if result["trajectory_success"] is not None]
    _emit(
        {
            "profile": params.profile,
            "houses": len(results),
            "exploration_steps": sum(result["exploration_steps"] for result in results),
            "trajectories": sum(result["trajectories"] for result in results),
            "expert_success": sum(rates) / len(rates) if rates else None,
        },
        "explore",
        args,
        params,
    )


def cmd_truth(args: argparse.Namespace, params: Params) -> None:
    """Every house's geodesic and line-of-sight tables (resumes: current ones are kept)."""
    from ptm.data.truth import remove_other_truths, write_truths

    houses = args.houses or all_houses(args.data)
    if not args.houses:
        remove_other_truths(args.data, houses)
    summary = write_truths(params, args.data, houses, workers=args.workers or cpu_workers())
    _emit({"profile": params.profile, **summary}, "truth", args, params)


def cmd_calibrate(args: argparse.Namespace, params: Params) -> None:
    """Measure the local oracle C on the training houses and fit oracle L's curve to its success."""
    from ptm.experiments.calibration import calibrate, success_by_distance_figure
    from ptm.io import atomic_path, write_png_atomic

    result = calibrate(params, args.data)
    summary = result["summary"]
    with atomic_path(outputs_dir(args, "results") / "calibration.csv") as tmp:
        result["pairs"].to_csv(tmp, index=False)
    figure = success_by_distance_figure(result["pairs"], result["curves"])
    write_png_atomic(figure, outputs_dir(args, "results") / "calibration.png")
    metrics = {
        "pairs": summary["pairs"],
        **{f"curve_{key}": value for key, value in summary["curve"].items()},
        **{f"curve_without_hint_{key}": value for key, value in summary["curve_without_hint"].items()},
        **{f"radius_m_at_{key}": value for key, value in summary["radius_m_at_threshold"].items()},
    }
    _emit(metrics, "calibrate", args, params)


TRAINABLE = ("encoder", "embeddings", "c", "c_nohint", "l", "r", "locator", "sptm_retrieval", "sptm_locomotion")


def cmd_train(args: argparse.Namespace, params: Params) -> None:
    """Train one network (or build the embedding cache); write metrics/train-<net>.json."""
    from ptm.learn.train import train

    _emit(train(params, args.data, args.network), f"train-{args.network}", args)


def cmd_show(args: argparse.Namespace, params: Params) -> None:
    """Preview pictures: `env` (house from above) or `pano` (panorama and views)."""
    import pandas as pd

    from ptm.viz.show import show_env, show_pano

    dirs = _dirs(args)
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


def cmd_evaluate(args: argparse.Namespace, params: Params) -> None:
    """Run one experiment (`experiments/<name>.yaml` or a YAML path); write metrics/<name>.json,
    results/<name>.csv and its figures; log the run to MLflow."""
    from ptm.experiments.registry import evaluate
    from ptm.experiments.spec import experiments_dir, find_experiment
    from ptm.io import atomic_path, write_png_atomic

    spec = find_experiment(args.experiment, args.experiments or experiments_dir(args.params))
    result = evaluate(
        spec, params, args.data, _paper(args), progress=not quiet(), workers=args.workers or cpu_workers()
    )
    args.timed_stage = spec.name
    write_json_atomic(outputs_dir(args, "metrics") / f"{spec.name}.json", result.metrics())
    with atomic_path(outputs_dir(args, "results") / f"{spec.name}.csv") as tmp:
        result.table.to_csv(tmp, index=False)
    for name, figure in result.figures.items():
        write_png_atomic(figure, outputs_dir(args, "results") / name)
    if not args.no_mlflow:
        from ptm.experiments.tracking import log_result

        log_result(result, params, args.data)
    print(result.table.to_json(orient="records", indent=1) if args.json else result.table.to_string(index=False))


def cmd_params(args: argparse.Namespace, params: Params) -> None:
    """Write the resolved params (profile and --set applied) to --out, or print them."""
    from ptm.config import resolved_text
    from ptm.io import write_bytes_atomic

    text = resolved_text(params)
    if args.out is None:
        print(text, end="")
        return
    write_bytes_atomic(args.out, text.encode())
    LOG.info("params: profile %s resolved into %s", params.profile, args.out)


def cmd_report(args: argparse.Namespace, params: Params) -> None:
    """Write reports/report.md and reports/report.html from the MLflow store alone."""
    from ptm.report.build import write_report
    from ptm.report.differences import choices_path

    written = write_report(params.profile, _paper(args), args.out, choices=choices_path(args.params))
    _emit(written, "report", args, params, (Path(written["markdown"]), Path(written["html"])))


def cmd_sweep(args: argparse.Namespace, params: Params) -> None:
    """Run (or resume) an Optuna study on the validation houses; write sweeps/<name>/best.yaml."""
    import yaml

    from ptm.experiments.spec import experiments_dir, find_experiment
    from ptm.sweeps.run import default_storage, run_sweep
    from ptm.sweeps.spec import load_sweep
    from ptm.sweeps.tracking import log_sweep

    sweep = load_sweep(args.spec)
    experiment = find_experiment(sweep.experiment, experiments_dir(args.params))
    try:
        experiment.method(sweep.method)
    except SpecError as exc:
        raise SpecError(f"{args.spec}: method: {exc}") from None
    folder = Path(args.spec).resolve().parent
    storage = args.storage or default_storage(folder, sweep.name)
    paper = _paper(args)

    def run(parent: str | None):
        return run_sweep(
            sweep,
            experiment,
            params,
            args.data,
            paper,
            storage,
            args.workers,
            folder,
            parent,
            os.environ.get("MLFLOW_TRACKING_URI"),
            progress=not quiet(),
        )

    study = run(None) if args.no_mlflow else log_sweep(sweep, params, run)
    best = yaml.safe_load((folder / sweep.name / "best.yaml").read_text())
    _emit(
        {
            "study": study.study_name,
            "storage": storage,
            "trials": len(study.trials),
            "states": {
                state.name: sum(trial.state == state for trial in study.trials)
                for state in {trial.state for trial in study.trials}
            },
            "best": best,
        },
        f"sweep-{sweep.name}",
        args,
    )


def cmd_plan(args: argparse.Namespace, params: Params) -> None:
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
        print(
            json.dumps(
                {
                    "profile": params.profile,
                    "measured": [run.params.profile for run in runs],
                    "cpus": args.cpus,
                    "stages": rows,
                }
            )
        )
        return
    measured = ", ".join(f"{run.params.profile} ({run.data_dir.parent})" for run in runs)
    print(f"plan for profile {params.profile} on {args.cpus} CPUs, from the measured runs {measured}")
    print(pd.DataFrame(rows).to_string(index=False, na_rep=""))


RENDER_PANORAMAS = 240  # `ptm bench render`: panoramas per measurement
PARALLEL_PANORAMAS = 960  # `ptm bench parallel`: 240 render in about 5 s per backend on tiny, short beside Ray's start


def cmd_bench(args: argparse.Namespace, params: Params) -> None:
    """Benchmarks that report ratios measured in one run."""
    if args.what == "render":
        from ptm.bench.render import bench_render

        result = bench_render(params, panoramas=args.panoramas or RENDER_PANORAMAS, workers=args.workers or 2)
    elif args.what == "localize":
        from ptm.bench.localize import bench_localize

        result = bench_localize(params, args.data, vertices=args.vertices)
    elif args.what == "control":
        from ptm.bench.control import bench_control

        result = bench_control(params, args.data)
    elif args.what == "evaluate":
        from ptm.bench.evaluate import bench_evaluate, benched_experiments
        from ptm.experiments.spec import experiments_dir, find_experiment

        folder = experiments_dir(args.params)
        specs = (
            [find_experiment(name, folder) for name in args.only.split(",")]
            if args.only
            else benched_experiments(folder)
        )
        result = bench_evaluate(params, args.data, specs, _paper(args), workers=args.workers or cpu_workers())
    elif args.what == "sweep":
        from ptm.bench.sweep import bench_sweep
        from ptm.experiments.spec import experiments_dir, find_experiment
        from ptm.sweeps.spec import load_sweep

        sweep = load_sweep(args.sweep)
        result = bench_sweep(
            sweep,
            find_experiment(sweep.experiment, experiments_dir(args.params)),
            params,
            args.data,
            _paper(args),
            args.trials,
        )
    elif args.what == "parallel":
        from ptm.bench.parallel import bench_parallel
        from ptm.experiments.spec import experiments_dir, find_experiment

        spec = find_experiment(args.only or "table1", experiments_dir(args.params))
        result = bench_parallel(
            params,
            args.data,
            spec,
            _paper(args),
            args.workers or 2,
            args.panoramas or PARALLEL_PANORAMAS,
            args.bench_episodes,
        )
    elif args.what == "slice":
        from ptm.plan.slice import run_slice

        out = args.out or Path("outputs") / f"{params.profile}_slice_run"
        result = run_slice(Path(args.params).resolve().parent, args.params, params.profile, args.fraction, out)
    elif args.what == "heads":
        from ptm.bench.heads import bench_heads

        result = bench_heads(args.data)
    elif args.what == "pipeline":
        from ptm.bench.pipeline import bench_pipeline

        stages = [name for name in args.stages.split(",") if name] if args.stages else None
        repo = Path(args.params).resolve().parent
        result = bench_pipeline(repo, params.profile, stages, args.against, args.top, args.out, args.data_from)
    elif args.what == "train":
        from ptm.bench.train import bench_train

        result = bench_train(params, args.data, steps=args.train_steps)
    else:
        from ptm.bench.build_map import bench_build_map

        result = bench_build_map(params, steps=args.steps)
    print(json.dumps(result, indent=None if args.json else 1, sort_keys=True))


def cmd_diagnose(args: argparse.Namespace, params: Params) -> None:
    """What limits a learned network: `l-ceiling` (how well any L could predict C's repeated outcomes),
    `c-teacher` (which of C's inputs predict its teacher's action, beside C's own agreement),
    `c-true-depth` (C trained and probed in a scratch folder on views that carry their exact free distances),
    `r-alignment` (R beside the best-aligned roll of the embeddings, on training and test houses) or
    `c-vision` (C beside copies of it with a random target or a frozen view, a blind hint follower, the local oracle
    C and the full-map expert, also from the lattice node C's views are read at, on the same test-house pairs) or
    `free-space` (whether the view embeddings tell a wall ahead from free floor, on the training and the test
    houses) or `target-locator` (whether the two panoramas' embeddings
    place a target in sight, on the training and the test houses) or `nav-trace` (C and the local oracle C driving PTM
    with the oracle L and R, traced step by step) or `sptm` (SPTM's retrieval and locomotion networks on its own
    kinds of pairs of the test houses, beside each with an input replaced and a rule with nothing trained)."""
    if args.what == "sptm":
        from ptm.diagnose.sptm import PAIRS_PER_SEQUENCE, sptm_diagnosis

        if args.pairs is not None and args.pairs < 2:
            raise InputError(f"--pairs {args.pairs}: expected at least 2 pairs per test-house sequence")
        result = sptm_diagnosis(params, args.data, args.pairs or PAIRS_PER_SEQUENCE)
    elif args.what == "c-vision":
        from ptm.learn.vision_probe import vision_diagnosis

        if args.pairs is not None and args.pairs < 1:
            raise InputError(f"--pairs {args.pairs}: expected at least 1 pair per house and distance")
        result = vision_diagnosis(params, args.data, per_distance=args.pairs, workers=cpu_workers())
    elif args.what == "c-teacher":
        from ptm.learn.teacher_probe import teacher_diagnosis

        result = teacher_diagnosis(params, args.data)
    elif args.what == "c-true-depth":
        from ptm.learn.true_depth import true_depth_diagnosis

        result = true_depth_diagnosis(params, args.data, workers=cpu_workers())
    elif args.what == "free-space":
        from ptm.learn.free_space import free_space_diagnosis

        result = free_space_diagnosis(params, args.data)
    elif args.what == "target-locator":
        from ptm.learn.target_locator import target_locator_diagnosis

        if args.pairs is not None and args.pairs < 1:
            raise InputError(f"--pairs {args.pairs}: expected at least 1 pair per training house")
        result = target_locator_diagnosis(params, args.data, **({"per_house": args.pairs} if args.pairs else {}))
    elif args.what == "nav-trace":
        from ptm.experiments.nav_trace import navigation_trace

        result = navigation_trace(params, args.data, args.episodes, args.length)
    elif args.what == "l-ceiling":
        from ptm.learn.ceiling import outcome_ceiling

        result = outcome_ceiling(params, args.data, args.repeats)
    else:
        from ptm.io import write_png_atomic
        from ptm.learn.alignment import alignment_diagnosis, alignment_figure

        result = alignment_diagnosis(params, args.data)
        if args.plot is not None:
            write_png_atomic(alignment_figure(result), args.plot)
    print(json.dumps(result, indent=None if args.json else 1, sort_keys=True))


HOUSE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*")  # a file name under <data>/envs: no '/', no '..'


def folder_arg(text: str) -> Path:
    """An argparse type: a folder, present or to be made, but not a file."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: is a file, expected a folder")
    return path


def house_name_arg(text: str) -> str:
    """An argparse type: a house name (letters, digits, '_' and '-'), so nothing it names leaves the data folder."""
    if not HOUSE_NAME.fullmatch(text):
        raise argparse.ArgumentTypeError(f"{text!r}: expected letters, digits, '_' and '-' only")
    return text


TRACKING_SCHEMES = ("sqlite", "postgresql", "mysql", "mssql", "http", "https", "file", "databricks")


def at_least_one(text: str) -> int:
    """An argparse type: an integer of at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer of at least 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer of at least 1, got {value}")
    return value


def _sqlite_folder(url: str, what: str) -> None:
    """A sqlite URL's folder must exist (sqlite would fail later with 'unable to open database file')."""
    path = url.split(":///", 1)[1] if ":///" in url else ""
    if path and path != ":memory:" and not Path(path).parent.is_dir():
        raise argparse.ArgumentTypeError(f"{what} {url!r}: folder {Path(path).parent} does not exist")


def tracking_uri_arg(text: str) -> str:
    """An argparse type: an MLflow tracking URI with a scheme MLflow knows (sqlite:///..., http://..., ...)."""
    scheme = text.split(":", 1)[0].split("+", 1)[0] if ":" in text else ""
    if scheme not in TRACKING_SCHEMES:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a tracking URI (expected one of {', '.join(f'{name}:' for name in TRACKING_SCHEMES)}...)"
        )
    if scheme == "sqlite":
        _sqlite_folder(text, "tracking URI")
    return text


def storage_arg(text: str) -> str:
    """An argparse type: an Optuna storage, a journal file (*.log, journal:PATH) in an existing folder or a
    SQLAlchemy URL."""
    from ptm.sweeps.run import is_journal

    if is_journal(text):
        folder = Path(text.removeprefix("journal:")).parent
        if not folder.is_dir():
            raise argparse.ArgumentTypeError(f"journal {text!r}: folder {folder} does not exist")
        return text
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError

    try:
        make_url(text)
    except ArgumentError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is neither a SQLAlchemy URL (sqlite:///PATH, postgresql://...) nor a journal file (*.log)"
        ) from None
    if text.startswith("sqlite"):
        _sqlite_folder(text, "storage")
    return text


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every verb."""
    common = _common()
    parser = argparse.ArgumentParser(prog="ptm", description=__doc__.splitlines()[0])
    verbs = parser.add_subparsers(dest="verb", required=True)

    envs = verbs.add_parser("envs", parents=[common], help="generate train and test houses")
    envs.add_argument("--mesh", type=Path, default=None, help="import this .obj mesh as a house instead")
    envs.add_argument(
        "--name", default=None, type=house_name_arg, help="house name for --mesh (default: the file's stem)"
    )
    envs.add_argument("--split", default="test", help="split for --mesh (train, test, or a name of its own)")
    envs.add_argument("--floor-z", type=float, default=None, help="floor height of --mesh (default: its lowest z)")
    envs.add_argument(
        "--up",
        default="z",
        choices=["z", "y"],
        help="which axis of --mesh points up (OBJ files often use y; default z)",
    )
    envs.set_defaults(func=cmd_envs)

    render = verbs.add_parser("render", parents=[common], help="render the observation stores")
    render.add_argument("--houses", nargs="*", default=None, help="only these houses")
    render.add_argument("--workers", type=at_least_one, default=None, help="pool size (default: render.workers)")
    render.set_defaults(func=cmd_render)

    explore = verbs.add_parser("explore", parents=[common], help="exploration sequences and expert trajectories")
    explore.add_argument("--houses", nargs="*", default=None, help="only these houses")
    explore.set_defaults(func=cmd_explore)

    truth = verbs.add_parser("truth", parents=[common], help="geodesic and line-of-sight tables of every house")
    truth.add_argument("--houses", nargs="*", default=None, help="only these houses")
    truth.add_argument(
        "--workers", type=at_least_one, default=None, help="processes, one house each (default: one per core)"
    )
    truth.set_defaults(func=cmd_truth)

    calibrate = verbs.add_parser(
        "calibrate", parents=[common], help="fit oracle L's curve to the local oracle C's measured success"
    )
    calibrate.set_defaults(func=cmd_calibrate)

    trainer = verbs.add_parser("train", parents=[common], help="train one network of section 4.1 (Lightning)")
    trainer.add_argument(
        "network",
        choices=TRAINABLE,
        help="in pipeline order: encoder, embeddings, c, c_nohint, l, r, sptm_retrieval, sptm_locomotion",
    )
    trainer.set_defaults(func=cmd_train)

    show = verbs.add_parser("show", parents=[common], help="write a preview PNG")
    show.add_argument("what", choices=["env", "pano", "map"])
    show.add_argument("--house", default=None, type=house_name_arg, help="house name (default: the first)")
    show.add_argument("--out", type=Path, default=None, help="PNG path (default: outputs/<what>-<house>.png)")
    show.add_argument("--x", type=float, default=None, help="pano: position x (default: an open spot)")
    show.add_argument("--y", type=float, default=None, help="pano: position y")
    show.add_argument("--theta-deg", type=float, default=0.0, help="pano: heading in degrees")
    show.add_argument("--sequence", type=int, default=0, help="map: exploration sequence")
    show.add_argument("--length", type=int, default=None, help="map: exploration steps (default: the longest)")
    show.set_defaults(func=cmd_show)

    evaluate = verbs.add_parser("evaluate", parents=[common], help="run an experiment: a paper table or figure")
    evaluate.add_argument(
        "experiment",
        help="a name from experiments/ (table1 ... table5, figure4, figure5) or the path of an experiment YAML",
    )
    evaluate.add_argument(
        "--experiments", type=Path, default=None, help="experiments folder (default: experiments/ beside --params)"
    )
    evaluate.add_argument("--json", action="store_true", help="print the table as JSON records")
    evaluate.add_argument(
        "--workers",
        type=at_least_one,
        default=None,
        help="processes, one house each (default: one per core; the rows do not depend on it)",
    )
    evaluate.set_defaults(func=cmd_evaluate)

    resolved = verbs.add_parser(
        "params", parents=[common], help="the params as resolved for one profile (DVC's record of what each stage read)"
    )
    resolved.add_argument("--out", type=Path, default=None, help="write them to this file (default: print them)")
    resolved.set_defaults(func=cmd_params)

    report = verbs.add_parser("report", parents=[common], help="write the report from MLflow (md + html)")
    report.add_argument("--out", type=folder_arg, default=Path("reports"), help="folder (default: reports/)")
    report.set_defaults(func=cmd_report)

    sweep = verbs.add_parser("sweep", parents=[common], help="an Optuna study of the thresholds (sweeps/*.yaml)")
    sweep.add_argument("spec", type=Path, help="the study spec, e.g. sweeps/ptm_success.yaml")
    sweep.add_argument(
        "--storage",
        default=None,
        type=storage_arg,
        help="any SQLAlchemy URL (postgresql://... for many machines) or a journal file (*.log); "
        "default: sqlite:///sweeps/<name>.db",
    )
    sweep.add_argument(
        "--workers", type=at_least_one, default=1, help="worker processes on this machine, or Ray tasks (default 1)"
    )
    sweep.set_defaults(func=cmd_sweep)

    diagnose = verbs.add_parser("diagnose", parents=[common], help="what limits a learned network (prints JSON)")
    diagnose.add_argument(
        "what",
        choices=[
            "c-teacher",
            "c-true-depth",
            "c-vision",
            "free-space",
            "l-ceiling",
            "nav-trace",
            "r-alignment",
            "sptm",
            "target-locator",
        ],
        help="c-teacher: how well the hint, the ray-cast free distances around C, and those distances as read "
        "from the frozen embeddings each predict the local oracle C's action C imitates (held-out agreement on "
        "the validation house), beside C's own. "
        "c-true-depth: C trained, in <data>/diagnostics/c-true-depth with an MLflow store of its own, on views "
        "followed by their exact ray-cast free distances, and probed as c-vision probes C. "
        "c-vision: C with a random target and with a frozen view beside C, a blind hint "
        "follower, the local oracle C and the full-map expert (also acting from the lattice node C's views are "
        "read at) and random actions on Table 5's test-house pairs. "
        "free-space: whether a linear probe on the view embeddings tells a wall ahead from "
        "free floor (ROC AUC on training and test houses). nav-trace: PTM navigating with the oracle L and R, "
        "once with C and once with the local oracle C: success, collisions and how often each "
        "goes forward with a wall ahead. l-ceiling: C rolled out again on L's test-house pairs; how well its outcomes predict "
        "each other, beside L. r-alignment: R's error beside the roll that best aligns the "
        "two panoramas' cached embeddings, on the same pairs of training and test houses. "
        "sptm: SPTM's retrieval network on its own temporal pairs of the test houses' sequences (ROC AUC, the "
        "shares above s_reach and s_local, beside a random first frame and the embeddings' cosine) and its "
        "locomotion network's agreement with the action taken (beside a random target and the commonest action). "
        "target-locator: how well a head of C's shape, trained on the training houses, places "
        "a target in sight within 2 m from the two panoramas, beside a constant, and the flow bearing's "
        "bearing error (nothing trained: the visual fix's bearing)",
    )
    diagnose.add_argument(
        "--pairs",
        type=int,
        default=None,
        help="c-vision: pairs per test house and distance (default: Table 5's); sptm: pairs per test-house "
        "sequence (default 400); target-locator: "
        "training pairs per training house, a fifth as many per test house (default 15000)",
    )
    diagnose.add_argument("--repeats", type=int, default=6, help="l-ceiling: runs of C on every pair (at least 2)")
    diagnose.add_argument(
        "--episodes",
        type=at_least_one,
        default=20,
        help="nav-trace: the first N fixed episodes of each test house (default 20)",
    )
    diagnose.add_argument(
        "--length",
        type=at_least_one,
        default=2000,
        help="nav-trace: exploration steps the map is built from (default 2000)",
    )
    diagnose.add_argument(
        "--plot",
        type=Path,
        default=None,
        help="r-alignment: also write a PNG of the median errors by distance band here",
    )
    diagnose.add_argument("--json", action="store_true", help="print one JSON object on one line")
    diagnose.set_defaults(func=cmd_diagnose)

    plan = verbs.add_parser(
        "plan", parents=[common], help="a profile's work, bytes and time per stage, scaled from a measured run"
    )
    plan.add_argument(
        "--measured",
        nargs="+",
        default=["."],
        help="measured runs' roots, each with data/params.yaml and metrics/timings (default: this pipeline's); "
        "two or more of different sizes split each stage's fixed cost from its per-work cost",
    )
    plan.add_argument("--cpus", type=at_least_one, default=2, help="CPUs (Ray's, or this machine's) to plan for")
    plan.add_argument("--gpus", type=int, default=0, help="GPUs for the training stages")
    plan.add_argument("--gpu-speedup", type=float, default=None, help="a training stage's speed-up on a GPU")
    plan.add_argument("--experiments", type=Path, default=None, help="experiments folder (default: beside --params)")
    plan.add_argument("--json", action="store_true", help="print one JSON object")
    plan.set_defaults(func=cmd_plan)

    bench = verbs.add_parser("bench", parents=[common], help="benchmarks")
    bench.add_argument(
        "what",
        choices=[
            "render",
            "localize",
            "build-map",
            "train",
            "control",
            "evaluate",
            "sweep",
            "parallel",
            "slice",
            "pipeline",
            "heads",
        ],
    )
    bench.add_argument("--json", action="store_true", help="print one JSON object on one line")
    bench.add_argument(
        "--panoramas",
        type=at_least_one,
        default=None,
        help=f"render, parallel: panoramas per measurement (default: render {RENDER_PANORAMAS}, parallel "
        f"{PARALLEL_PANORAMAS}: a few seconds of rendering per backend leaves the ratio to Ray's start-up)",
    )
    bench.add_argument(
        "--workers",
        type=at_least_one,
        default=None,
        help="render: pool size to compare with one worker; evaluate: processes (default: one per core); "
        "parallel: local workers and Ray nodes (default 2)",
    )
    bench.add_argument(
        "--episodes", dest="bench_episodes", type=at_least_one, default=4, help="parallel: episodes per house"
    )
    bench.add_argument("--vertices", type=int, default=2000, help="localize: vertices in the map")
    bench.add_argument("--steps", type=int, default=2000, help="build-map: exploration length")
    bench.add_argument("--sweep", type=Path, default=Path("sweeps/ptm_success.yaml"), help="sweep: the study spec")
    bench.add_argument("--trials", type=int, default=4, help="sweep: trials per measurement")
    bench.add_argument(
        "--only",
        default=None,
        help="evaluate: comma-separated experiments (default: all but the swept ones); parallel: the experiment "
        "(default table1)",
    )
    bench.add_argument("--train-steps", type=int, default=10, help="train: optimiser steps per measurement")
    bench.add_argument(
        "--fraction", type=float, default=0.25, help="slice: the share of the profile's counts its pipeline runs"
    )
    bench.add_argument(
        "--out",
        type=Path,
        default=None,
        help="slice: the run's folder (default: outputs/PROFILE_slice_run; resumed); pipeline: an empty folder to "
        "build and keep the workspaces in (default: a temporary one, removed)",
    )
    bench.add_argument(
        "--stages",
        default=None,
        help="pipeline: comma-separated DVC stages to time, with what they need (default: every stage)",
    )
    bench.add_argument(
        "--against",
        default=None,
        metavar="REV",
        help="pipeline: also time the same stages at commit REV, alternating stage by stage, and print the ratios",
    )
    bench.add_argument(
        "--data-from",
        type=Path,
        default=None,
        metavar="ROOT",
        help="pipeline: run only --stages, on a copy of the data/ of the finished run at ROOT (upstream skipped)",
    )
    bench.add_argument(
        "--top",
        type=int,
        default=0,
        metavar="N",
        help="pipeline: from a separate profiled run, each stage's N functions with the most cumulative time",
    )
    bench.set_defaults(func=cmd_bench)
    return parser


UNWRITABLE = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EACCES, errno.EPERM})  # a
# write the machine refused (no room, a read-only or foreign folder), not a bug: one line, not a traceback


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `ptm` console script."""
    keep_freed_memory()
    profile_process()
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    handler: Callable[[argparse.Namespace, Params], None] = args.func
    with tracking_at(args.tracking_uri), unwaited_cpu() as workers_cpu_s:
        try:
            params = load_params(args.params, args.profile, [*args.overrides, *backend_overrides(args)])
            started, cpu_started = time.perf_counter(), cpu_seconds()
            with quiet_if(args.quiet):
                handler(args, params)
            if getattr(args, "timed_stage", None):  # a stage that wrote its metrics: its time, for `ptm plan`
                timing = Timing(
                    args.timed_stage,
                    params.profile,
                    time.perf_counter() - started,
                    cpu_seconds() - cpu_started + workers_cpu_s(),
                    machine_cpus(),
                )
                write_timing(outputs_dir(args, "metrics"), timing)
        except PtmError as exc:
            print(f"ptm: error: {exc}", file=sys.stderr)
            return 2
        except OSError as exc:
            if exc.errno not in UNWRITABLE:
                raise
            print(
                f"ptm: error: cannot write {exc.filename or 'a file'}: {exc.strerror}; what was finished is kept, "
                "and a rerun resumes once there is room and permission",
                file=sys.stderr,
            )
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
