"""`ptm bench NAME`: benchmarks that report ratios measured in one run, one table entry per benchmark."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ptm.cli.arguments import at_least_one
from ptm.cli.output import paper_beside
from ptm.cli.verb import Choice, table_verb
from ptm.config import Params

RENDER_PANORAMAS = 240  # `ptm bench render`: panoramas per measurement
PARALLEL_PANORAMAS = 960  # `ptm bench parallel`: 240 render in about 5 s per backend on tiny, short beside Ray's start


def _experiments(args: argparse.Namespace) -> Path:
    from ptm.experiments.spec import experiments_dir

    return experiments_dir(args.params)


def _render(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.bench.render import bench_render

    return bench_render(params, panoramas=args.panoramas or RENDER_PANORAMAS, workers=args.workers or 2)


def _localize(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.bench.localize import bench_localize

    return bench_localize(params, args.data, vertices=args.vertices)


def _build_map(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.bench.build_map import bench_build_map

    return bench_build_map(params, steps=args.steps)


def _train(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.bench.train import bench_train

    return bench_train(params, args.data, steps=args.train_steps)


def _control(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.bench.control import bench_control

    return bench_control(params, args.data)


def _evaluate(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.bench.evaluate import bench_evaluate, benched_experiments
    from ptm.experiments.spec import find_experiment
    from ptm.parallel import cpu_workers

    folder = _experiments(args)
    only = args.only.split(",") if args.only else None
    specs = [find_experiment(name, folder) for name in only] if only else benched_experiments(folder)
    return bench_evaluate(params, args.data, specs, paper_beside(args), workers=args.workers or cpu_workers())


def _sweep(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.bench.sweep import bench_sweep
    from ptm.experiments.spec import find_experiment
    from ptm.sweeps.spec import load_sweep

    sweep = load_sweep(args.sweep)
    experiment = find_experiment(sweep.experiment, _experiments(args))
    return bench_sweep(sweep, experiment, params, args.data, paper_beside(args), args.trials)


def _parallel(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.bench.parallel import bench_parallel
    from ptm.experiments.spec import find_experiment

    spec = find_experiment(args.only or "table1", _experiments(args))
    panoramas = args.panoramas or PARALLEL_PANORAMAS
    return bench_parallel(
        params, args.data, spec, paper_beside(args), args.workers or 2, panoramas, args.bench_episodes
    )


def _slice(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.plan.slice import run_slice

    out = args.out or Path("outputs") / f"{params.profile}_slice_run"
    return run_slice(Path(args.params).resolve().parent, args.params, params.profile, args.fraction, out)


def _pipeline(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.bench.pipeline import bench_pipeline

    stages = [name for name in args.stages.split(",") if name] if args.stages else None
    repo = Path(args.params).resolve().parent
    return bench_pipeline(repo, params.profile, stages, args.against, args.top, args.out, args.data_from)


def _heads(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.bench.heads import bench_heads

    return bench_heads(args.data)


BENCHMARKS: dict[str, Choice] = {
    "render": Choice(
        "panoramas/s of the pool, raw `getCameraImage` views/s, the overhead ratio, the pool's speed-up and bytes "
        "per panorama",
        _render,
    ),
    "localize": Choice(
        "the trained L over N vertices of a test house: the whole network on every pair against the factorized one "
        "(each vertex's directions and descriptor computed once)",
        _localize,
    ),
    "build-map": Choice("seconds and size of a PTM (and SPTM's graph) built from one N-step exploration", _build_map),
    "train": Choice(
        "training samples/s of R's head on cached embeddings and of the same head with the encoder end to end on "
        "pixels",
        _train,
    ),
    "control": Choice(
        "our trained C against Stable-Baselines3's A2C (same env, same env steps) and a random policy on the same "
        "test-house pairs (needs `pip install -e '.[rl]'`)",
        _control,
    ),
    "evaluate": Choice("each experiment's wall seconds on the pipeline's data (`--only` picks them)", _evaluate),
    "sweep": Choice("a study's trials per hour with two one-thread workers against one", _sweep),
    "parallel": Choice(
        "the local pool of two workers against a local Ray cluster of two one-CPU nodes (render and `evaluate "
        "table1` throughput ratios, and whether both write the same bytes)",
        _parallel,
    ),
    "slice": Choice(
        "the profile's pipeline on a share F of its counts, at its sizes, for `ptm plan --measured`", _slice
    ),
    "pipeline": Choice(
        "each DVC stage's wall and CPU seconds in a scratch workspace of this tree, beside commit REV's in the same "
        "call (`ratio_total`, `ratio_by_stage`); `--top N`: each stage's N costliest functions, from a separate "
        "profiled run",
        _pipeline,
    ),
    "heads": Choice(
        "microseconds per row of the trained L, R and C heads as navigation calls them (folded, numpy), at batch "
        "sizes 1 to 64, in float64 and float32, with the ratios",
        _heads,
    ),
}


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--panoramas",
        type=at_least_one,
        default=None,
        help=f"render, parallel: panoramas per measurement (default: render {RENDER_PANORAMAS}, parallel "
        f"{PARALLEL_PANORAMAS}: a few seconds of rendering per backend leaves the ratio to Ray's start-up)",
    )
    parser.add_argument(
        "--workers",
        type=at_least_one,
        default=None,
        help="render: pool size to compare with one worker; evaluate: processes (default: one per core); "
        "parallel: local workers and Ray nodes (default 2)",
    )
    parser.add_argument(
        "--episodes", dest="bench_episodes", type=at_least_one, default=4, help="parallel: episodes per house"
    )
    parser.add_argument("--vertices", type=int, default=2000, help="localize: vertices in the map")
    parser.add_argument("--steps", type=int, default=2000, help="build-map: exploration length")
    parser.add_argument("--sweep", type=Path, default=Path("sweeps/ptm_success.yaml"), help="sweep: the study spec")
    parser.add_argument("--trials", type=int, default=4, help="sweep: trials per measurement")
    parser.add_argument(
        "--only",
        default=None,
        help="evaluate: comma-separated experiments (default: all but the swept ones); parallel: the experiment "
        "(default table1)",
    )
    parser.add_argument("--train-steps", type=int, default=10, help="train: optimiser steps per measurement")
    _pipeline_arguments(parser)


def _pipeline_arguments(parser: argparse.ArgumentParser) -> None:
    """The arguments of the benches that run a pipeline: slice and pipeline."""
    parser.add_argument(
        "--fraction", type=float, default=0.25, help="slice: the share of the profile's counts its pipeline runs"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="slice: the run's folder (default: outputs/PROFILE_slice_run; resumed); pipeline: an empty folder to "
        "build and keep the workspaces in (default: a temporary one, removed)",
    )
    parser.add_argument(
        "--stages",
        default=None,
        help="pipeline: comma-separated DVC stages to time, with what they need (default: every stage)",
    )
    parser.add_argument(
        "--against",
        default=None,
        metavar="REV",
        help="pipeline: also time the same stages at commit REV, alternating stage by stage, and print the ratios",
    )
    parser.add_argument(
        "--data-from",
        type=Path,
        default=None,
        metavar="ROOT",
        help="pipeline: run only --stages, on a copy of the data/ of the finished run at ROOT (upstream skipped)",
    )
    parser.add_argument(
        "--top",
        type=int,
        default=0,
        metavar="N",
        help="pipeline: from a separate profiled run, each stage's N functions with the most cumulative time",
    )


VERBS = (
    table_verb(
        "bench",
        "benchmarks",
        "Benchmarks that report ratios measured in one run (absolute times vary by machine and day); each prints "
        "one JSON object:",
        BENCHMARKS,
        _arguments,
    ),
)
