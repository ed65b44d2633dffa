"""`ptm bench slice`: a profile's pipeline run for real on a slice of its counts, for `ptm plan` to scale from.

A plan scaled from a smaller profile carries that profile's cost per item over to another's items: micro's
32-pixel panoramas and 64-wide heads cost a different share of start-up than tiny's. A slice keeps the target
profile's sizes (its houses, resolution, networks, exploration lengths, step budgets and epochs) and multiplies
only how many of each item it makes (training samples, labelled pairs, imitation and actor-critic steps,
exploration sequences, trajectories, calibration pairs and Table 5 pairs) by `fraction`. `dvc repro` of it, in a throwaway
git + DVC repository, leaves a measured run (`data/params.yaml`, `metrics/timings/`) whose stages cost what the
target's items cost, so `ptm plan --measured` extrapolates only the number of items.
"""

from __future__ import annotations

import copy
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from ptm.config import ParamsError, load_params, value_at
from ptm.errors import InputError
from ptm.io import write_bytes_atomic
from ptm.plan.timings import read_timings
from ptm.plan.work import PIPELINE_SWEEPS
from ptm.workspace_env import TOOLS, pipeline_env

SCALED_COUNTS = (  # the keys that count items; every other key (a size) is the target's
    "explore.sequences_per_house",
    "explore.trajectories_per_house",
    "oracle.calibration_pairs_per_house",
    "training.encoder_samples",
    "training.head_samples",
    "training.c.imitation.steps",
    "training.c.imitation.validation_steps",
    "training.c.actor_critic.updates",
    "training.c.actor_critic.critic_warmup",
    "training.c.actor_critic.validation_pairs",
    "training.c.actor_critic.validation_every",
    "training.l.pretrain_samples",
    "training.l.label_pairs",
    "training.l.calibration_pairs",
    "training.table5_pairs_per_house",
    "training.locator.pairs_per_house",
)  # not nav.episodes_per_house: an evaluation's maps and episodes both grow with the sequences, so scaling
# the sequences alone keeps their mix, which one measured time cannot split
PIPELINE_FILES = (
    "dvc.yaml",
    *(f"sweeps/{name}.yaml" for name in PIPELINE_SWEEPS),
    "reports/paper.yaml",
    "docs/choices.md",
)
PIPELINE_FOLDERS = ("ptm", "experiments", "scenes")


def slice_document(params_path: Path, profile: str, fraction: float) -> dict[str, Any]:
    """`params_path` as a params document whose chosen profile, `<profile>_slice`, is `profile` with each
    count of `SCALED_COUNTS` multiplied by `fraction` (rounded, at least 1)."""
    if not 0 < fraction <= 1:
        raise InputError(f"--fraction {fraction:g}: expected a share of the profile's counts in (0, 1]")
    resolved = load_params(params_path, profile)
    scaled = {key: max(1, round(value_at(resolved, key) * fraction)) for key in SCALED_COUNTS}
    try:
        load_params(params_path, profile, [f"{key}={value}" for key, value in scaled.items()])
    except ParamsError as exc:
        raise InputError(f"--fraction {fraction:g} leaves counts that {profile} cannot run with: {exc}") from None
    document = yaml.safe_load(Path(params_path).read_text())
    block = copy.deepcopy(document["profiles"][profile] or {})
    for key, value in scaled.items():
        *sections, last = key.split(".")
        node = block
        for section in sections:
            if not isinstance(node.get(section), dict):
                node[section] = {}
            node = node[section]
        node[last] = value
    name = f"{profile}_slice"
    document["profiles"][name] = block
    document["profile"] = name
    return document


def pipeline_workspace(repo: Path, work: Path, document: dict[str, Any]) -> None:
    """A git + DVC repository at `work` holding the pipeline of `repo` (its code, stages, experiments, scenes,
    pipeline sweep and report spec) and `document` as its params.yaml, written last: a folder with a
    params.yaml is a whole workspace."""
    for folder in PIPELINE_FOLDERS:
        shutil.copytree(repo / folder, work / folder, ignore=shutil.ignore_patterns("__pycache__"))
    for name in PIPELINE_FILES:
        (work / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(repo / name, work / name)
    dvc = str(TOOLS / "dvc")
    for command in (["git", "init", "-q"], [dvc, "init", "-q"], [dvc, "config", "core.analytics", "false"]):
        subprocess.run(command, cwd=work, check=True, capture_output=True)
    shutil.copytree(repo / ".dvc" / "plots", work / ".dvc" / "plots")
    write_bytes_atomic(work / "params.yaml", yaml.safe_dump(document, sort_keys=False).encode())


def run_slice(repo: Path, params_path: Path, profile: str, fraction: float, out: Path) -> dict[str, Any]:
    """`dvc repro` of `profile`'s slice in `out` (resumed where a run of the same slice stopped): its stage
    timings and the command that plans from them."""
    document = slice_document(params_path, profile, fraction)
    text = yaml.safe_dump(document, sort_keys=False)
    out = Path(out).resolve()
    if (out / "params.yaml").exists():
        if (out / "params.yaml").read_text() != text:
            raise InputError(f"{out}: holds a run of another slice (its params.yaml differs); choose another --out")
    elif out.exists() and any(out.iterdir()):
        raise InputError(f"{out}: not empty and not a whole slice workspace; choose another --out, or empty it")
    else:
        pipeline_workspace(Path(repo), out, document)
    started = time.perf_counter()
    done = subprocess.run(
        [str(TOOLS / "dvc"), "repro"],
        cwd=out,
        env=pipeline_env(out / "mlflow.db"),
        stdout=sys.stderr,
        stderr=sys.stderr,
    )
    if done.returncode != 0:  # dvc's own lines (each stage as it starts, and the failure) went to stderr above
        raise InputError(f"{out}: dvc repro of the slice failed (rc {done.returncode}); run it again to resume")
    timings = read_timings(out / "metrics")
    return {
        "profile": profile,
        "fraction": fraction,
        "run": str(out),
        "repro_wall_s": round(time.perf_counter() - started, 1),
        "stages_wall_s": {stage: round(timing.wall_s, 1) for stage, timing in sorted(timings.items())},
        "plan": f"ptm plan --profile {profile} --measured {out}",
    }
