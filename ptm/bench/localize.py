"""`ptm bench localize`: the trained L over N vertices, whole network per pair against factorized, in one run."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from pytorch_lightning.utilities import AttributeDict

from ptm.config import Params
from ptm.data.observations import Observation
from ptm.learn.modules import PairModule
from ptm.learn.store import embedding_tables, load_weights, weights_path
from ptm.models.inputs import network_view_indices
from ptm.models.learned import LearnedReachability
from ptm.sim.geometry import Pose
from ptm.sim.house import split_houses


def naive_scores(module: PairModule, query: Observation, vertices: list[Observation], batch: int) -> np.ndarray:
    """L(query, v) with the whole head run on every pair."""
    embedding_of = [cast(np.ndarray, obs.embedding) for obs in vertices]  # all built with their embedding
    query_embedding = cast(np.ndarray, query.embedding)
    indices = network_view_indices(len(query_embedding), cast(AttributeDict, module.hparams).views)
    q = torch.from_numpy(query_embedding[indices].astype(np.float32))
    out = []
    with torch.no_grad():
        for start in range(0, len(vertices), batch):
            chunk = torch.stack(
                [torch.from_numpy(v[indices].astype(np.float32)) for v in embedding_of[start : start + batch]]
            )
            pairs = torch.cat([q.unsqueeze(0).expand(len(chunk), -1, -1), chunk], dim=1)
            out.append(torch.sigmoid(module(pairs)[:, 0]))
    return torch.cat(out).numpy()


def bench_localize(
    params: Params, data_dir: Path, vertices: int = 2000, batch: int = 250, seed: int = 0
) -> dict[str, Any]:
    """Time one localization of a query against `vertices` observations of a test house both ways."""
    module = load_weights(weights_path(data_dir, "l"), "l", PairModule)
    house = split_houses(data_dir, "test")[0]
    table = embedding_tables(params, data_dir, [house])[house]
    rng = np.random.default_rng(seed)
    nodes = table.lattice.positions[rng.integers(len(table.lattice), size=vertices + 1)]
    headings = rng.uniform(-np.pi, np.pi, size=vertices + 1)
    observations = [Observation(None, Pose(x, y, t), table.row(x, y, t)) for (x, y), t in zip(nodes, headings)]
    query, memory = observations[0], observations[1:]
    started = time.perf_counter()
    naive = naive_scores(module, query, memory, batch)
    naive_ms = (time.perf_counter() - started) * 1000
    factorized = LearnedReachability(module)
    started = time.perf_counter()
    factorized.scores(query, memory)
    setup_ms = (time.perf_counter() - started) * 1000
    repeats = 5
    started = time.perf_counter()
    for _ in range(repeats):
        fast = factorized.scores(query, memory)
    factorized_ms = (time.perf_counter() - started) * 1000 / repeats
    return {
        "vertices": vertices,
        "house": house,
        "embedding": int(table.embeddings.shape[2]),
        "torch_threads": torch.get_num_threads(),
        "naive_ms": naive_ms,
        "factorized_ms": factorized_ms,
        "speedup": naive_ms / factorized_ms,
        "factorized_first_call_ms": setup_ms,
        "max_abs_difference": float(np.abs(naive - fast).max()),
        "network": str(weights_path(data_dir, "l")),
        "target": {"speedup": ">= 50 at 2000 vertices"},
    }
