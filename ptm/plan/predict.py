"""A profile's plan from measured runs: each stage's time split into a fixed and a per-work part, and scaled.

For stage s with driver d (`ptm.plan.work`) and p = min(CPUs, the stage's independent items) parallel
workers (a training stage, one process, keeps its measured parallelism), wall seconds are modelled as
w = a + b * d / p and CPU-seconds as c = a_c + b_c * d:

- from two or more measured runs (profiles of different sizes on this machine), a and b are the least-squares
  fit over them (a within [0, the smallest measured time], b >= 0): a is what the stage pays whatever
  its size (starting Python, importing torch and pybullet, Lightning's and MLflow's set-up);
- from one run, a is the smallest time any measured stage took, and b follows from that run alone.

Bytes: a data stage's outputs scale with the driver from the largest measured run; a network's with its
hidden width squared. With `gpus`, training stages run `gpu_speedup` times faster: no GPU is measured
here, so that factor is the caller's (from `ptm bench train` on a GPU machine).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ptm.config import Params
from ptm.errors import InputError
from ptm.plan.timings import Timing
from ptm.plan.work import StageWork

DATA_OUTPUTS = {  # stage -> its folder under data/
    "envs": "envs",
    "render": "obs",
    "explore": "explore",
    "truth": "truth",
    "calibrate": "calibration",
    "train-embeddings": "embeddings",
}


@dataclass(frozen=True)
class StagePlan:
    """One stage's planned work, bytes and time."""

    stage: str
    work_ratio: float  # its driver over the largest measured run's
    counts: Mapping[str, float]
    bytes: float | None  # None: the measured run wrote nothing under data/ for it
    cpu_s: float
    wall_s: float
    measured_wall_s: float  # in the largest measured run


def folder_bytes(path: Path) -> int:
    """Bytes of the files under `path` (0 where it is missing)."""
    return sum(item.stat().st_size for item in Path(path).rglob("*") if item.is_file())


def stage_bytes(stage: str, data_dir: Path) -> int | None:
    """What a measured stage left under `data_dir`: its data folder, or a trained network's folder."""
    if stage in DATA_OUTPUTS:
        return folder_bytes(Path(data_dir) / DATA_OUTPUTS[stage])
    if stage.startswith("train-"):
        return folder_bytes(Path(data_dir) / "models" / stage.removeprefix("train-"))
    return None


@dataclass(frozen=True)
class MeasuredRun:
    """A run `ptm plan` scales from: its params, its stages' work and timings, and its data folder."""

    params: Params
    work: Mapping[str, StageWork]
    timings: Mapping[str, Timing]
    data_dir: Path


def _fit(points: list[tuple[float, float]], floor: float) -> tuple[float, float]:
    """Least-squares a, b of y = a + b x over (x, y) points, a within [0, min y], b >= 0; one point: a = floor."""
    xs, ys = np.array([x for x, _ in points]), np.array([y for _, y in points])
    if len(points) == 1 or np.ptp(xs) <= 0:
        a = min(floor, float(ys.min()))
        return a, float(((ys - a) / np.maximum(xs, 1e-12)).mean())
    b, a = np.polyfit(xs, ys, 1)
    a = float(np.clip(a, 0.0, ys.min()))
    b = max(float(((ys - a) * xs).sum() / (xs**2).sum()), 0.0)  # the slope refitted with a held
    return a, b


def _parallel(work: StageWork, cpus: int, measured: int | None = None) -> int:
    return max(1, measured if work.parallel == 1 and measured is not None else min(cpus, work.parallel))


def plan_stages(
    target: list[StageWork],
    runs: list[MeasuredRun],
    target_params: Params,
    cpus: int,
    gpus: int = 0,
    gpu_speedup: float | None = None,
) -> list[StagePlan]:
    """Every target stage that a measured run timed, planned on `cpus` CPUs (and `gpus` GPUs)."""
    if gpus and not gpu_speedup:
        raise InputError("--gpus: give --gpu-speedup as well (no GPU is measured on this machine)")
    if not runs or not any(run.timings for run in runs):
        raise InputError("no measured stage timings to plan from")
    floor_wall = min(timing.wall_s for run in runs for timing in run.timings.values())
    floor_cpu = min(timing.cpu_s for run in runs for timing in run.timings.values())
    plans = []
    for work in target:
        measured = [
            (run, run.work[work.stage], run.timings[work.stage])
            for run in runs
            if work.stage in run.timings and work.stage in run.work and run.work[work.stage].driver > 0
        ]
        if not measured:
            continue
        machine = measured[0][2].cpus
        walls = [(base.driver / _parallel(base, timing.cpus), timing.wall_s) for _, base, timing in measured]
        a, b = _fit(walls, floor_wall)
        a_cpu, b_cpu = _fit([(base.driver, timing.cpu_s) for _, base, timing in measured], floor_cpu)
        parallel = _parallel(work, cpus, min(machine, max(base.parallel for _, base, _ in measured)))
        variable = b * work.driver / parallel
        if gpus and work.stage.startswith("train-"):
            variable /= float(gpu_speedup or 1.0)
        largest_run, largest, largest_timing = max(measured, key=lambda item: item[1].driver)
        written = stage_bytes(work.stage, largest_run.data_dir)
        network = work.stage.startswith("train-") and work.stage != "train-embeddings"
        scale = (
            (target_params.networks.hidden / largest_run.params.networks.hidden) ** 2
            if network
            else work.driver / largest.driver
        )
        plans.append(
            StagePlan(
                work.stage,
                work.driver / largest.driver,
                dict(work.counts),
                None if written is None else written * scale,
                a_cpu + b_cpu * work.driver,
                a + variable,
                largest_timing.wall_s,
            )
        )
    return plans


def plan_table(plans: list[StagePlan]) -> list[dict[str, object]]:
    """The plan as rows (totals last), for printing or JSON."""
    rows: list[dict[str, object]] = [
        {
            "stage": plan.stage,
            "work_ratio": round(plan.work_ratio, 4),
            **{name: round(value, 1) for name, value in plan.counts.items()},
            "bytes": None if plan.bytes is None else round(plan.bytes),
            "cpu_s": round(plan.cpu_s, 1),
            "wall_s": round(plan.wall_s, 1),
            "measured_wall_s": round(plan.measured_wall_s, 1),
        }
        for plan in plans
    ]
    rows.append(
        {
            "stage": "total",
            "bytes": round(sum(plan.bytes or 0.0 for plan in plans)),
            "cpu_s": round(sum(plan.cpu_s for plan in plans), 1),
            "wall_s": round(sum(plan.wall_s for plan in plans), 1),
            "measured_wall_s": round(sum(plan.measured_wall_s for plan in plans), 1),
        }
    )
    return rows
