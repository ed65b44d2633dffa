"""Where a verb's files go, how it prints and logs its summary, and how a stage's time is recorded."""

from __future__ import annotations

import argparse
import json
import logging
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ptm.config import Params
from ptm.io import write_json_atomic

LOG = logging.getLogger("ptm")


def outputs_dir(args: argparse.Namespace, kind: str) -> Path:
    """`metrics` or `results` of this run: under --outputs, else beside the data folder, so a run on other data
    never replaces the pipeline's files."""
    return (args.outputs if args.outputs is not None else Path(args.data).parent) / kind


def data_dirs(args: argparse.Namespace) -> dict[str, Path]:
    """The folders of the world's data under --data: `envs`, `obs` and `explore`."""
    return {"envs": args.data / "envs", "obs": args.data / "obs", "explore": args.data / "explore"}


def emit(
    summary: Any,
    stage: str | None = None,
    args: argparse.Namespace | None = None,
    params: Params | None = None,
    artifacts: tuple[Path, ...] = (),
) -> str | None:
    """Print a stage's summary, write it to metrics/<stage>.json (with `args`) and (with `params` too) log it as an
    MLflow run; the stage whose metrics it wrote, for `stage_timing`."""
    if stage is not None and args is not None:
        write_json_atomic(outputs_dir(args, "metrics") / f"{stage}.json", summary)
        LOG.info("%s: summary written to %s", stage, outputs_dir(args, "metrics") / f"{stage}.json")
    if args is not None and params is not None and not args.no_mlflow:
        from ptm.tracking.runs import log_summary

        LOG.info("%s: logged as MLflow run %s", stage, log_summary(stage or "", params, summary, artifacts))
    print(json.dumps(summary, indent=1, sort_keys=True))
    return stage if args is not None else None


def paper_beside(args: argparse.Namespace) -> Any:
    """`reports/paper.yaml` beside the params file."""
    from ptm.experiments.paper import load_paper, paper_path

    return load_paper(paper_path(args.params))


@dataclass
class StageClock:
    """What `stage_timing` records: the stage a verb ran (None: a verb that is no pipeline stage)."""

    stage: str | None = None


@contextmanager
def stage_timing(metrics: Path, profile: str) -> Iterator[StageClock]:
    """Time the block; once it ends without an error, a stage it named gets its wall and CPU seconds (the fan-out
    workers' included) in metrics/timings/, for `ptm plan`."""
    from ptm.plan.timings import Timing, cpu_seconds, machine_cpus, write_timing
    from ptm.profiling import unwaited_cpu

    clock = StageClock()
    with unwaited_cpu() as workers_cpu_s:
        started, cpu_started = time.perf_counter(), cpu_seconds()
        yield clock
        if clock.stage:
            wall, cpu = time.perf_counter() - started, cpu_seconds() - cpu_started + workers_cpu_s()
            write_timing(metrics, Timing(clock.stage, profile, wall, cpu, machine_cpus()))
