"""`ptm bench heads`: what one row of each trained navigation head costs, by batch size and float width.

Navigation calls the folded heads of L, R and C (`ptm.models.networks.FoldedHead`) a few rows at a time and
in float64, so that a row's output does not depend on the rows beside it. This bench measures, in one run on
the trained heads, the microseconds per row at each batch size in float64 and in float32: what batching the
episodes that step together would buy, and what float32 would buy beside it.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path
from typing import Any

import numpy as np

from ptm.learn.modules import PairModule, RotationModule
from ptm.learn.store import load_weights, weights_path
from ptm.models.learned import TrainedNetwork
from ptm.models.networks import FoldedHead

BATCHES = (1, 4, 16, 64)
HEAD_MODULES = {"l": PairModule, "r": RotationModule, "c": PairModule}


def cast_head(head: FoldedHead, dtype: type[np.floating[Any]]) -> FoldedHead:
    """A copy of `head` whose matrices are `dtype`."""
    cast = copy.copy(head)
    cast.layers = [(weight.astype(dtype), bias.astype(dtype)) for weight, bias in head.layers]
    return cast


def microseconds_per_row(head: FoldedHead, batch: int, dtype: type[np.floating[Any]], seconds: float) -> float:
    """Mean microseconds per row of `head` on random (batch, inputs) rows of `dtype`, over about `seconds`."""
    inputs = np.random.default_rng(0).normal(size=(batch, head.layers[0][0].shape[0])).astype(dtype)
    head(inputs)  # the first call pays for allocations
    calls, started = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - started) < seconds or calls < 3:
        head(inputs)
        calls += 1
    return elapsed / calls / batch * 1e6


def bench_heads(data_dir: Path, batches: tuple[int, ...] = BATCHES, seconds: float = 0.5) -> dict[str, Any]:
    """Per trained head: its layer widths, microseconds per row by float width and batch size, and the ratios
    that matter (the largest batch over one row, float32 over float64 at each batch)."""
    result: dict[str, Any] = {}
    for name, module_class in HEAD_MODULES.items():
        module: TrainedNetwork = load_weights(weights_path(data_dir, name), name, module_class).eval()
        head = FoldedHead(module.head.first, module.head.rest)
        costs = {
            width: {
                batch: round(microseconds_per_row(cast_head(head, dtype), batch, dtype, seconds), 2)
                for batch in batches
            }
            for width, dtype in (("float64", np.float64), ("float32", np.float32))
        }
        result[name] = {
            "widths": [head.layers[0][0].shape[0], *(weight.shape[1] for weight, _ in head.layers)],
            "us_per_row": costs,
            "batched_over_single": {
                width: round(costs[width][batches[-1]] / costs[width][batches[0]], 3) for width in costs
            },
            "float32_over_float64": {
                batch: round(costs["float32"][batch] / costs["float64"][batch], 3) for batch in batches
            },
        }
    return result
