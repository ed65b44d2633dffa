"""`ptm bench pipeline`: the pipeline's DVC stages timed one by one in scratch workspaces, this tree beside
another commit on the same machine in the same call.

Each workspace is a git + DVC repository holding one tree (this checkout's files, or `git archive` of the
other commit) with its params.yaml set to the profile, its own MLflow sqlite store, and its code first on
PYTHONPATH, so the `ptm` that its stages call is its own. Stages run in topological order with
`dvc repro --single-item`; with two workspaces they alternate stage by stage, so that the machine's drift
over the hour falls on both alike. A stage's seconds are its wall time and the CPU time of every process
it ran: those waited for (dvc, the verb, its subprocesses) and the pool workers a fork server started, which
record their own (PTM_CPU_DIR). `top` runs the stages again after the timed runs, in a
third workspace of this tree (a resumable stage rerun in place would find its work done), under cProfile in
every process (PTM_PROFILE_DIR), so that profiling never weighs on the timings.

With `data_from` (a finished run's root), each workspace starts from a copy of that run's `data/` and only
the named stages run: an evaluation's cost is then measured in minutes, without the trainings before it,
on the same inputs for both trees (which must both read that run's files).
"""

from __future__ import annotations

import graphlib
import io
import os
import pstats
import re
import resource
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ptm.errors import InputError
from ptm.experiments.pair_cache import CACHE_ROOT
from ptm.io import write_bytes_atomic
from ptm.profiling import CPU_ENV, PROFILE_ENV, recorded_cpu_s
from ptm.workspace_env import TOOLS, pipeline_env

EDGE = re.compile(r'^"(?P<up>[^"]+)" -> "(?P<down>[^"]+)";$')
NODE = re.compile(r'^"(?P<name>[^"]+)";$')
LOG_TAIL = 40  # lines of a failed stage's output quoted in the error


@dataclass(frozen=True)
class Workspace:
    """One tree's scratch repository and the environment its stages run in."""

    label: str  # "this" or the other commit's name as given
    commit: str
    root: Path
    env: dict[str, str]

    def dvc(self, *args: str, extra_env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
        """`dvc ARGS` in the workspace (output captured)."""
        return subprocess.run(
            [str(TOOLS / "dvc"), *args],
            cwd=self.root,
            env={**self.env, **(extra_env or {})},
            capture_output=True,
            text=True,
        )


def git(repo: Path, *args: str) -> str:
    """`git ARGS` in `repo`, its stdout; a failure is an InputError with git's message."""
    done = subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise InputError(f"git {' '.join(args)} in {repo}: {done.stderr.strip() or f'rc {done.returncode}'}")
    return done.stdout


def copy_tree_files(repo: Path, root: Path) -> None:
    """The checkout's files as git sees them (tracked ones as they are now, and untracked ones it does not
    ignore), copied to `root`."""
    for name in git(repo, "ls-files", "-z", "--cached", "--others", "--exclude-standard").split("\0"):
        source = repo / name
        if name and source.is_file():
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, root / name)


def extract_commit(repo: Path, commit: str, root: Path) -> None:
    """`git archive` of `commit`, unpacked in `root`."""
    archive = subprocess.run(["git", "-C", str(repo), "archive", "--format=tar", commit], capture_output=True)
    if archive.returncode != 0:
        raise InputError(f"--against {commit}: git archive failed: {archive.stderr.decode().strip()}")
    with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
        tar.extractall(root, filter="data")


def make_workspace(repo: Path, against: str | None, root: Path, profile: str, data_from: Path | None) -> Workspace:
    """A scratch repository at `root` holding this checkout's tree (`against` None) or `against`'s, and a copy of
    `data_from`'s data when given."""
    root.mkdir(parents=True)
    if against is None:
        copy_tree_files(repo, root)
        commit = git(repo, "rev-parse", "HEAD").strip() + ("+changes" if git(repo, "status", "--porcelain") else "")
    else:
        commit = git(repo, "rev-parse", "--verify", f"{against}^{{commit}}").strip()
        extract_commit(repo, commit, root)
    params_file = root / "params.yaml"
    if not params_file.is_file() or not (root / "dvc.yaml").is_file():
        raise InputError(f"{against or 'this tree'}: no params.yaml and dvc.yaml at its root to run the pipeline of")
    document = yaml.safe_load(params_file.read_text())
    if profile not in (document.get("profiles") or {}):
        raise InputError(f"{against or 'this tree'}: params.yaml has no profile {profile!r}")
    write_bytes_atomic(params_file, yaml.safe_dump({**document, "profile": profile}, sort_keys=False).encode())
    subprocess.run(["git", "init", "-q"], cwd=root, check=True, capture_output=True)
    env = {**pipeline_env(root / "mlflow.db"), "PYTHONPATH": str(root), "DVC_NO_ANALYTICS": "1"}
    env.pop(PROFILE_ENV, None)
    space = Workspace("this" if against is None else against, commit, root, env)
    if data_from is not None:
        seed_data(space, data_from, profile)
    return space


def parse_dag(dot: str) -> dict[str, set[str]]:
    """Each stage's upstream stages, from `dvc dag --dot`."""
    upstream: dict[str, set[str]] = {}
    for line in dot.splitlines():
        line = line.strip()
        if edge := EDGE.match(line):
            upstream.setdefault(edge["down"], set()).add(edge["up"])
            upstream.setdefault(edge["up"], set())
        elif node := NODE.match(line):
            upstream.setdefault(node["name"], set())
    return upstream


def stages_to_run(upstream: dict[str, set[str]], targets: list[str] | None) -> list[str]:
    """The `targets` and everything upstream of them (every stage without targets), upstream first; ties in
    name order, so two workspaces with the same stages list them alike."""
    if targets is None:
        wanted = set(upstream)
    else:
        unknown = [name for name in targets if name not in upstream]
        if unknown:
            raise InputError(f"--stages: no stage {unknown[0]!r} in dvc.yaml (have {sorted(upstream)})")
        wanted, frontier = set(), list(targets)
        while frontier:
            stage = frontier.pop()
            if stage not in wanted:
                wanted.add(stage)
                frontier += upstream[stage]
    return upstream_first({stage: upstream[stage] & wanted for stage in wanted})


def upstream_first(upstream: dict[str, set[str]]) -> list[str]:
    """The stages of a dependency map, each after its upstream ones; ties in name order."""
    sorter = graphlib.TopologicalSorter(upstream)
    sorter.prepare()
    order: list[str] = []
    while sorter.is_active():
        ready = sorted(sorter.get_ready())
        order += ready
        sorter.done(*ready)
    return order


def workspace_stages(space: Workspace, targets: list[str] | None, upstream_done: bool = False) -> dict[str, set[str]]:
    """The stages `targets` need in `space`'s dvc.yaml (the targets alone when `upstream_done`), each with its
    upstream stages among them."""
    dag = space.dvc("dag", "--dot")
    if dag.returncode != 0:
        raise InputError(f"{space.label}: dvc dag failed: {dag.stderr.strip()}")
    upstream = parse_dag(dag.stdout)
    order = stages_to_run(upstream, targets)
    kept = set(order) & set(targets or ()) if upstream_done else set(order)
    return {stage: upstream[stage] & kept for stage in kept}


def interleaved(plans: list[dict[str, set[str]]]) -> list[str]:
    """One order for the workspaces' stages in which each stage comes after its upstream ones in every workspace
    (two commits' dvc.yaml may order them differently: each must still run its own in a valid order)."""
    merged: dict[str, set[str]] = {}
    for plan in plans:
        for stage, upstream in plan.items():
            merged.setdefault(stage, set()).update(upstream)
    return upstream_first(merged)


def seed_data(space: Workspace, data_from: Path, profile: str) -> None:
    """A copy of the finished run's `data/` (its params among them) in the workspace, less its cache of learned L
    and R (`ptm.experiments.pair_cache`): every workspace computes its pairs itself, as a fresh run does."""
    source = Path(data_from) / "data"
    if not (source / "params.yaml").is_file():
        raise InputError(f"--data-from {data_from}: no data/params.yaml there (expected a finished pipeline run)")
    ran = (yaml.safe_load((source / "params.yaml").read_text()) or {}).get("profile")
    if ran != profile:
        raise InputError(f"--data-from {data_from}: a run of profile {ran!r}, not {profile!r}; pass --profile {ran}")
    shutil.copytree(
        source,
        space.root / "data",
        symlinks=True,
        ignore=lambda folder, _: [CACHE_ROOT] if Path(folder) == source else [],
    )


def children_cpu_s() -> float:
    """User and system seconds of every child process this one has waited for."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_stage(space: Workspace, stage: str, extra_env: dict[str, str] | None = None) -> dict[str, float]:
    """Run one stage in `space` alone; its wall and CPU seconds. A failure is an InputError quoting its output."""
    with tempfile.TemporaryDirectory(prefix="cpu-", dir=space.root) as workers:
        started, cpu_started = time.perf_counter(), children_cpu_s()
        done = space.dvc("repro", "--single-item", stage, extra_env={CPU_ENV: workers, **(extra_env or {})})
        wall = time.perf_counter() - started
        cpu = children_cpu_s() - cpu_started + recorded_cpu_s(Path(workers))
    if done.returncode != 0:
        tail = "\n".join((done.stdout + done.stderr).splitlines()[-LOG_TAIL:])
        raise InputError(f"{space.label} ({space.root}): stage {stage} failed (rc {done.returncode}):\n{tail}")
    return {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2)}


def function_name(filename: str, line: int, function: str, code_root: Path) -> str:
    """`path:line(function)`, the path relative to the workspace for its own code, else the file's name."""
    path = Path(filename)
    shown = path.relative_to(code_root) if path.is_relative_to(code_root) else path.name
    return f"{shown}:{line}({function})"


def top_functions(folder: Path, count: int, code_root: Path) -> dict[str, list[dict[str, Any]]]:
    """Over every process's profile in `folder`: the `count` functions of the workspace's own code with the
    most cumulative time (the verb's entry point and run function, `ptm/cli/`, left out: they hold
    everything), and the `count` functions of any code with the most time of their own (numpy's products,
    pybullet's calls)."""
    files = sorted(str(path) for path in folder.glob("*.prof"))
    if not files:
        return {"cumulative": [], "self": []}
    stats = pstats.Stats(*files, stream=io.StringIO()).stats  # type: ignore[attr-defined]
    cumulative, own = [], []
    for (filename, line, function), (_, calls, self_s, cumulative_s, _) in stats.items():
        row = {"function": function_name(filename, line, function, code_root), "calls": calls}
        own.append({**row, "self_s": round(self_s, 2)})
        ours = Path(filename).is_relative_to(code_root / "ptm")
        if ours and not Path(filename).is_relative_to(code_root / "ptm" / "cli"):
            cumulative.append({**row, "cumulative_s": round(cumulative_s, 2)})
    cumulative.sort(key=lambda row: (-row["cumulative_s"], row["function"]))
    own.sort(key=lambda row: (-row["self_s"], row["function"]))
    return {"cumulative": cumulative[:count], "self": own[:count]}


def ratio(this: float, other: float) -> float | None:
    """this / other, rounded; None when the other took no time."""
    return round(this / other, 3) if other > 0 else None


def timed_summary(times: dict[str, dict[str, float]], space: Workspace) -> dict[str, Any]:
    """One workspace's seconds per stage and in all."""
    return {
        "commit": space.commit,
        "order": list(times),  # the order they ran in (the JSON's objects print sorted)
        "stages": times,
        "total_wall_s": round(sum(row["wall_s"] for row in times.values()), 2),
        "total_cpu_s": round(sum(row["cpu_s"] for row in times.values()), 2),
    }


def bench_pipeline(
    repo: Path,
    profile: str,
    targets: list[str] | None,
    against: str | None,
    top: int,
    out: Path | None,
    data_from: Path | None = None,
) -> dict[str, Any]:
    """Time `targets` (and what they need; every stage without them) of `profile`'s pipeline for this tree and,
    with `against`, for that commit too; with `top`, each stage's `top` costliest functions of this tree's code;
    with `data_from`, the targets alone on a copy of that run's data."""
    if top < 0:
        raise InputError(f"--top {top}: expected a count of functions, 0 or more")
    if data_from is not None and not targets:
        raise InputError("--data-from needs --stages: the stages to time on the finished run's data")
    scratch = Path(tempfile.mkdtemp(prefix="ptm-bench-pipeline-")) if out is None else Path(out).resolve()
    if out is not None and scratch.exists() and any(scratch.iterdir()):
        raise InputError(f"--out {scratch}: not empty; the bench builds its workspaces in an empty folder")
    try:
        spaces = [make_workspace(repo, None, scratch / "this", profile, data_from)]
        if against is not None:
            spaces.append(make_workspace(repo, against, scratch / "against", profile, data_from))
        plans = [workspace_stages(space, targets, data_from is not None) for space in spaces]
        merged = interleaved(plans)
        orders = [[stage for stage in merged if stage in plan] for plan in plans]
        times: list[dict[str, dict[str, float]]] = [{} for _ in spaces]
        for stage in merged:
            for index, space in enumerate(spaces):
                if stage in plans[index]:
                    print(f"bench pipeline: {space.label}: {stage}", file=sys.stderr, flush=True)
                    times[index][stage] = run_stage(space, stage)
        result: dict[str, Any] = {
            "profile": profile,
            "cpus": os.cpu_count(),
            "data_from": None if data_from is None else str(Path(data_from).resolve()),
            **timed_summary(times[0], spaces[0]),
        }
        if against is not None:
            result["against"] = timed_summary(times[1], spaces[1])
            result["ratio_total"] = ratio(result["total_wall_s"], result["against"]["total_wall_s"])
            shared = [stage for stage in orders[0] if stage in times[1]]
            result["ratio_by_stage"] = {
                stage: ratio(times[0][stage]["wall_s"], times[1][stage]["wall_s"]) for stage in shared
            }
        if top:
            profiled = make_workspace(repo, None, scratch / "profiled", profile, data_from)
            result["top"] = profiled_stages(profiled, orders[0], top, scratch / "profiles")
        return result
    finally:
        if out is None:
            shutil.rmtree(scratch, ignore_errors=True)


def profiled_stages(
    space: Workspace, order: list[str], count: int, folder: Path
) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """Each stage run in `space` under cProfile in every process: its `count` costliest functions."""
    profiles = {}
    for stage in order:
        stage_folder = folder / stage.replace("@", "_")
        print(f"bench pipeline: profiling {stage}", file=sys.stderr, flush=True)
        run_stage(space, stage, {PROFILE_ENV: str(stage_folder)})
        profiles[stage] = top_functions(stage_folder, count, space.root)
    return profiles
