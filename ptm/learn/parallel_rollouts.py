"""`run_pairs` spread over worker processes: each opens the houses and C once, then rolls out whole batches.

A batch is seeded by its first pair's position alone and C acts on `STEP_THREADS` torch threads
everywhere, so the rows are the same bytes however the batches are shared out (one process included).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from tqdm import tqdm

from ptm.config import Params
from ptm.data.ground_truth import GroundTruth
from ptm.data.truth import load_truths
from ptm.learn.control_env import ControlHouse, open_control_houses
from ptm.learn.modules import PairModule
from ptm.learn.rollouts import BATCH_PAIRS, Pair, PairTasks, roll_batch, run_pairs
from ptm.learn.store import embedding_tables, load_weights, weights_path
from ptm.parallel import STEP_THREADS, pool_results, worker_updates

BATCHES_PER_SHARE = 4  # a worker's unit of work: small enough to keep every worker busy to the end


@dataclass(frozen=True)
class RolloutSetting:
    """What every process opens to roll C out: `network`'s weights and the houses `names` of a data directory."""

    params: Params
    data_dir: Path
    names: tuple[str, ...]
    network: str = "c"

    def open(self) -> tuple[list[ControlHouse], list[GroundTruth], PairModule]:
        """The control houses, their truths and the policy."""
        houses = open_control_houses(
            self.params, self.data_dir, list(self.names), embedding_tables(self.params, self.data_dir, list(self.names))
        )
        policy = load_weights(weights_path(self.data_dir, self.network), self.network, PairModule)
        return houses, load_truths(self.params, self.data_dir, list(self.names)), policy


def run_pairs_in_workers(
    setting: RolloutSetting,
    pairs: list[Pair],
    budget: int,
    with_hint: bool,
    workers: int,
    desc: str | None = "rollouts",
    batch: int = BATCH_PAIRS,
    batches_per_share: int = BATCHES_PER_SHARE,
) -> pd.DataFrame:
    """`run_pairs` on `pairs` with C from `setting`, over `workers` processes (in this one for 1, or for pairs that
    make one share alone: starting workers would cost more than it saves)."""
    size = batch * batches_per_share
    if workers <= 1 or len(pairs) <= size:
        houses, truths, policy = setting.open()
        try:
            return run_pairs(PairTasks(setting.params, houses, truths, pairs, budget, with_hint), policy, batch, desc)
        finally:
            for house in houses:
                house.scene.close()
    calls = [
        (setting, pairs[first : first + size], first, batch, budget, with_hint) for first in range(0, len(pairs), size)
    ]
    with tqdm(total=len(pairs), desc=desc, disable=desc is None) as bar:
        shares = pool_results(
            _share_rows,
            calls,
            workers,
            ["ptm.learn.parallel_rollouts"],
            STEP_THREADS,
            bar.update,
            setting.params.parallel,
        )
    return pd.DataFrame([row for rows in shares for row in rows])


_WORKER: dict[str, Any] = {}


def _share_rows(
    setting: RolloutSetting, share: list[Pair], first: int, batch: int, budget: int, with_hint: bool
) -> list[dict]:
    """The rows of one share of pairs (from position `first`, `batch` at a time), in a worker that keeps what it
    opened."""
    if _WORKER.get("setting") != setting:
        _WORKER["setting"], _WORKER["opened"] = setting, setting.open()
    houses, truths, policy = _WORKER["opened"]
    tasks, rows = PairTasks(setting.params, houses, truths, share, budget, with_hint), []
    for offset in range(0, len(share), batch):
        chunk = share[offset : offset + batch]
        rows += roll_batch(tasks, policy, chunk, first + offset)
        worker_updates().put(len(chunk))
    return rows
