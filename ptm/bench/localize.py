"""`ptm bench localize`: L over N vertices, naive (whole network per pair) against factorized, in one run."""

from __future__ import annotations

import time
from typing import Any

import torch

from ptm.config import Params
from ptm.models.networks import FactorizedReachability, ReachabilityNet


def bench_localize(params: Params, vertices: int = 2000, embedding: int = 1024, batch: int = 250,
                   seed: int = 0) -> dict[str, Any]:
    """Time one localization of a query against `vertices` random panoramas both ways."""
    torch.manual_seed(seed)
    views, size = params.camera.network_views, params.camera.view_size
    net = ReachabilityNet(views, embedding).eval()
    generator = torch.Generator().manual_seed(seed)
    vertex_views = torch.randint(0, 256, (vertices, views, 3, size, size), dtype=torch.uint8, generator=generator)
    query = torch.randint(0, 256, (views, 3, size, size), dtype=torch.uint8, generator=generator)
    with torch.no_grad():
        started = time.perf_counter()
        naive = torch.cat([net(query.unsqueeze(0).expand(min(batch, vertices - i), -1, -1, -1, -1),
                               vertex_views[i : i + batch]) for i in range(0, vertices, batch)])
        naive_ms = (time.perf_counter() - started) * 1000
    started = time.perf_counter()
    factorized = FactorizedReachability(net, vertex_views, batch)
    setup_ms = (time.perf_counter() - started) * 1000
    factorized.scores(query)
    repeats = 5
    started = time.perf_counter()
    for _ in range(repeats):
        fast = factorized.scores(query)
    factorized_ms = (time.perf_counter() - started) * 1000 / repeats
    return {
        "vertices": vertices, "views_per_panorama": views, "view_size": size, "embedding": embedding,
        "torch_threads": torch.get_num_threads(), "naive_ms": naive_ms, "factorized_ms": factorized_ms,
        "speedup": naive_ms / factorized_ms, "factorized_setup_ms": setup_ms,
        "max_abs_difference": float((naive - fast).abs().max()), "target": {"speedup": ">= 50 at 2000 vertices"},
    }
