"""`ptm bench parallel`: this machine's process pool against a local Ray cluster of as many one-CPU nodes, in
one run: render throughput, an evaluation's time, and whether both write the same bytes."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from ptm.bench.render import bench_house
from ptm.config import Params
from ptm.data.render import render_houses
from ptm.experiments.paper import Paper
from ptm.experiments.registry import evaluate
from ptm.experiments.spec import ExperimentSpec

NODE_MEMORY = 200 * 2**20  # each node's object store: the fan-outs pass small inputs and rows only


def _backends(params: Params, address: str) -> dict[str, Params]:
    ray = params.parallel.model_copy(update={"backend": "ray", "ray_address": address})
    local = params.parallel.model_copy(update={"backend": "local"})
    return {"local": params.model_copy(update={"parallel": local}), "ray": params.model_copy(update={"parallel": ray})}


def _files(folder: Path) -> dict[str, bytes]:
    return {str(path.relative_to(folder)): path.read_bytes() for path in sorted(folder.rglob("*")) if path.is_file()}


def _render(backends: dict[str, Params], workers: int, panoramas: int) -> dict[str, Any]:
    """Panoramas/s of each backend on one generated house (after a warm-up render that starts the workers)."""
    params = backends["local"]
    chunk = max(1, panoramas // (4 * workers))
    rates, stores = {}, {}
    with tempfile.TemporaryDirectory(prefix="ptm-bench-parallel-") as work:
        envs_dir = Path(work) / "envs"
        house = bench_house(params, envs_dir)[0]
        for name, chosen in backends.items():
            chosen = chosen.model_copy(update={"render": chosen.render.model_copy(update={"chunk_size": chunk})})
            warm = Path(work) / f"warm-{name}"
            render_houses(chosen, envs_dir, warm, [house], workers, node_limit=2 * workers * chunk, progress=False)
            out = Path(work) / name
            summary = render_houses(chosen, envs_dir, out, [house], workers, node_limit=panoramas, progress=False)
            rates[name], stores[name] = summary["panoramas_per_s"], _files(out)
    return {"rates": rates, "same_bytes": stores["local"] == stores["ray"]}


def _evaluate(
    backends: dict[str, Params], data_dir: Path, spec: ExperimentSpec, paper: Paper, workers: int, episodes: int
) -> dict[str, Any]:
    """Seconds of `spec` on each backend (`episodes` per house), and whether its table's CSV is the same."""
    seconds, tables = {}, {}
    for name, params in backends.items():
        params = params.model_copy(update={"nav": params.nav.model_copy(update={"episodes_per_house": episodes})})
        start = time.perf_counter()
        result = evaluate(spec, params, data_dir, paper, workers=workers)
        seconds[name] = time.perf_counter() - start
        tables[name] = result.table.to_csv(index=False)
    return {"seconds": seconds, "same_bytes": tables["local"] == tables["ray"]}


def bench_parallel(
    params: Params, data_dir: Path, spec: ExperimentSpec, paper: Paper, workers: int, panoramas: int, episodes: int
) -> dict[str, Any]:
    """The local pool of `workers` processes against a Ray cluster of `workers` one-CPU nodes started here."""
    import ray
    from ray.cluster_utils import Cluster

    node: dict[str, Any] = {"num_cpus": 1, "object_store_memory": NODE_MEMORY, "include_dashboard": False}
    cluster = Cluster(initialize_head=True, head_node_args=node)
    try:
        for _ in range(workers - 1):
            cluster.add_node(**node)
        cluster.wait_for_nodes()
        backends = _backends(params, cluster.address)
        render = _render(backends, workers, panoramas)
        evaluation = _evaluate(backends, data_dir, spec, paper, workers, episodes)
    finally:
        ray.shutdown()
        cluster.shutdown()
    return {
        "profile": params.profile,
        "workers": workers,
        "ray_nodes": workers,
        "panoramas": panoramas,
        "render_panoramas_per_s": {name: round(rate, 2) for name, rate in render["rates"].items()},
        "render_ray_vs_local": round(render["rates"]["ray"] / render["rates"]["local"], 3),
        "experiment": spec.name,
        "episodes_per_house": episodes,
        "evaluate_seconds": {name: round(value, 2) for name, value in evaluation["seconds"].items()},
        "evaluate_ray_vs_local": round(evaluation["seconds"]["local"] / evaluation["seconds"]["ray"], 3),
        "same_bytes": render["same_bytes"] and evaluation["same_bytes"],
        "same_bytes_render": render["same_bytes"],
        "same_bytes_evaluate": evaluation["same_bytes"],
        "targets": {"render_ray_vs_local": ">= 0.85", "evaluate_ray_vs_local": ">= 0.85", "same_bytes": "true"},
    }
