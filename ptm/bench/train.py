"""`ptm bench train`: training throughput of a head on cached embeddings against the same head end to end."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import torch

from ptm.config import Params
from ptm.learn.fitting import view_source
from ptm.learn.modules import RotationModule, SamplesDataModule
from ptm.learn.store import embedding_tables
from ptm.learn.train_rotation import rotation_module, rotation_set
from ptm.sim.house import split_houses


def samples_per_second(module: RotationModule, data: SamplesDataModule, steps: int) -> float:
    """Training samples per second over `steps` optimiser steps (gathering the views included)."""
    optimiser = torch.optim.Adam(module.parameters(), lr=1e-3)
    module.train()
    batches = iter(data.train_dataloader())
    next(batches)  # warm-up outside the clock
    started = time.perf_counter()
    seen = 0
    for _ in range(steps):
        batch = next(batches)
        optimiser.zero_grad()
        module._step(batch, "train").backward()
        optimiser.step()
        seen += len(batch["label"])
    return seen / (time.perf_counter() - started)


def bench_train(params: Params, data_dir: Path, steps: int = 10) -> dict[str, Any]:
    """R's head trained on the cache and end to end on pixels, measured in one run."""
    houses = split_houses(data_dir, "train")
    embedding_tables(params, data_dir, houses)  # a clear error when the cache is missing
    batch = params.training.batch_size
    _, samples = rotation_set(params, data_dir, "train", batch * (steps + 1), "bench")
    results = {}
    for name, pixels in (("head", False), ("e2e", True)):
        module = rotation_module(params, pixels)
        data = SamplesDataModule(samples, view_source(params, data_dir, houses, pixels), batch)
        results[f"{name}_samples_per_s"] = samples_per_second(module, data, steps)
    return {
        **results,
        "ratio": results["head_samples_per_s"] / results["e2e_samples_per_s"],
        "batch_size": batch,
        "steps": steps,
        "views_per_sample": 5,
        "torch_threads": torch.get_num_threads(),
        "target": {"head_samples_per_s": ">= 2000"},
    }
