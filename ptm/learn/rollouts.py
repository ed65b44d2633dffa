"""Many local-control tasks run side by side with one network: L's labels (section 4.1.2) and Table 5.

Pairs are (start, target) frames of exploration sequences drawn as for the oracle's calibration
(`ptm.data.track.sample_pairs`); the hint is the noisy odometry composed between them. C acts as
`training.c.actions` says (drawn from its softmax, seeded per batch of pairs, or the most probable action),
as it does in navigation, for at most `budget` steps.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import cast

import numpy as np
import pandas as pd
import torch
from pytorch_lightning.utilities import AttributeDict
from tqdm import tqdm

from ptm.config import Params
from ptm.data.ground_truth import GroundTruth
from ptm.data.track import sample_pairs
from ptm.learn.control_env import ControlHouse, LocalControlEnv, split_observation
from ptm.learn.embeddings import front_bin
from ptm.learn.modules import PairModule
from ptm.parallel import STEP_THREADS, torch_threads
from ptm.sim.geometry import Pose

BATCH_PAIRS = 128  # pairs stepped side by side, C acting on all of them at once


@dataclass(frozen=True)
class Pair:
    """One task: house index, sequence, start and target steps."""

    house: int
    sequence: int
    start: int
    target: int


@dataclass(frozen=True)
class PairTasks:
    """Pairs and what `run_pairs` needs to roll a policy out on them."""

    params: Params
    houses: list[ControlHouse]
    truths: list[GroundTruth]
    pairs: list[Pair]
    budget: int
    with_hint: bool


def draw_pairs(
    params: Params,
    houses: list[ControlHouse],
    names: list[str],
    per_house: int,
    max_distance_m: float,
    salt: int,
    far_fraction: float = 0.0,
) -> list[Pair]:
    """`per_house` pairs in each house, spread over its sequences, seeded by house name.

    A `far_fraction` of them join any two frames of a sequence (anywhere in the house), the rest lie
    within `max_distance_m` and the calibration's step gap.
    """
    pairs = []
    for index, (house, name) in enumerate(zip(houses, names)):
        rng = np.random.default_rng(np.random.SeedSequence(params.seed, spawn_key=(salt, zlib.crc32(name.encode()))))
        for sequence, track in enumerate(house.tracks):
            count = len(range(sequence, per_house, len(house.tracks)))
            far = int(round(count * far_fraction))
            pairs += [
                Pair(index, sequence, start, target)
                for start, target in sample_pairs(
                    track, count - far, max_distance_m, params.oracle.calibration_max_gap_steps, rng
                )
            ]
            starts = rng.integers(len(track), size=far)
            targets = (starts + rng.integers(1, len(track), size=far)) % len(track)
            pairs += [Pair(index, sequence, int(start), int(target)) for start, target in zip(starts, targets)]
    return pairs


def run_pairs(
    tasks: PairTasks, policy: PairModule, batch: int = BATCH_PAIRS, desc: str | None = "rollouts"
) -> pd.DataFrame:
    """Roll C out on every pair of `tasks`; one row per pair with distances, lattice nodes, front bins and the outcome
    (a bar named `desc`; None: no bar).

    A pair farther apart than `budget` forward steps, the success radius and three standard deviations of
    the accumulated motion noise is failed without stepping: no sequence of actions reaches it. Pairs
    run `batch` at a time, each batch seeded by its first pair's position alone, and C acts on one torch
    thread (`STEP_THREADS`): its sums round the same way in every process, whatever the cores.
    """
    rows_out, pairs = [], tasks.pairs
    with tqdm(total=len(pairs), desc=desc, disable=desc is None) as bar, torch_threads(STEP_THREADS):
        for first in range(0, len(pairs), batch):
            rows_out += roll_batch(tasks, policy, pairs[first : first + batch], first)
            bar.update(len(pairs[first : first + batch]))
    return pd.DataFrame(rows_out)


def _pair_row(params: Params, truth: GroundTruth, pair: Pair, start: Pose, target: Pose, bins: int) -> dict:
    """A pair's row before its rollout: where it starts and ends, its distances, and whether it starts there."""
    geodesic, straight = truth.travel_distances(np.array([[start.x, start.y]]), np.array([[target.x, target.y]]))
    return {
        "house": pair.house,
        "sequence": pair.sequence,
        "start": pair.start,
        "target": pair.target,
        "geodesic_m": float(geodesic[0]),
        "straight_m": float(straight[0]),
        "node_start": int(truth.lattice.nearest(start.x, start.y)[0]),
        "front_start": int(front_bin(start.theta, bins)),
        "node_target": int(truth.lattice.nearest(target.x, target.y)[0]),
        "front_target": int(front_bin(target.theta, bins)),
        "reached": start.distance(target) <= params.nav.success_radius_m,
        "steps": 0,
    }


def roll_batch(tasks: PairTasks, policy: PairModule, chunk: list[Pair], first: int) -> list[dict]:
    """`run_pairs`'s rows for the batch `chunk` of `tasks`' pairs that starts at position `first`."""
    params, houses, budget = tasks.params, tasks.houses, tasks.budget
    policy.eval()
    bins, sampled = houses[0].table.bins, params.training.c.samples_actions
    envs = [
        LocalControlEnv(params, houses, tasks.with_hint, seed=params.seed + first + offset)
        for offset in range(len(chunk))
    ]
    observations, infos = [], []
    for env, pair in zip(envs, chunk):
        track = houses[pair.house].tracks[pair.sequence]
        start, target = track.pose(pair.start), track.pose(pair.target)
        observations.append(env.start(pair.house, start, target, track.odometry_between(pair.start, pair.target)))
        infos.append(_pair_row(params, tasks.truths[pair.house], pair, start, target, bins))
    farthest = (
        budget * params.motion.forward_m
        + params.nav.success_radius_m
        + 3.0 * params.motion.actuation_sigma_xy_m * budget**0.5
    )
    active = [not info["reached"] and info["straight_m"] <= farthest for info in infos]
    state = np.stack(observations)
    draws = torch.Generator().manual_seed(params.seed * 1_000_003 + first)
    for _ in range(budget):
        if not any(active):
            break
        with torch.no_grad():
            views, hint = split_observation(torch.from_numpy(state), cast(AttributeDict, policy.hparams).views)
            logits = policy(views, hint)[:, :3]
            actions = (
                torch.multinomial(torch.softmax(logits, 1), 1, generator=draws)[:, 0] if sampled else logits.argmax(1)
            ).tolist()
        for index, env in enumerate(envs):
            if not active[index]:
                continue
            state[index], _, reached, truncated, _ = env.step(actions[index])
            infos[index]["steps"] += 1
            if reached or truncated:
                infos[index]["reached"] = bool(reached)
                active[index] = False
    return infos
