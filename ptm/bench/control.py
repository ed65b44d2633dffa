"""`ptm bench control`: our C against a reference agent (Stable-Baselines3's A2C) on the same local-control task.

Both train on `LocalControlEnv` over the training houses (ours: the `c` stage, imitation plus
actor-critic; SB3: A2C from scratch for the same number of environment steps as our actor-critic
phase) and are scored on the same pairs of the test houses, with a uniformly random policy beside them.
Needs the `rl` extra (`pip install -e '.[rl]'`).
"""

from __future__ import annotations

import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any, cast

import torch

from ptm.config import Params
from ptm.data.truth import load_truths
from ptm.errors import InputError
from ptm.learn.control_env import LocalControlEnv, control_houses
from ptm.learn.modules import PairModule
from ptm.learn.rollouts import PairTasks, draw_pairs, run_pairs
from ptm.learn.store import load_weights, weights_path


class PolicyAdapter(torch.nn.Module):
    """Any callable on flat env observations, with the interface `run_pairs` expects of C."""

    def __init__(self, logits_of, views: int) -> None:
        super().__init__()
        self.logits_of, self.hparams = logits_of, SimpleNamespace(views=views)

    def forward(self, views: torch.Tensor, extra: torch.Tensor | None = None) -> torch.Tensor:
        """(B, 4) scores: three action logits and a zero."""
        flat = torch.cat([views.flatten(1), cast(torch.Tensor, extra)], dim=1)  # run_pairs hands the hint
        logits = self.logits_of(flat)
        return torch.cat([logits, torch.zeros(len(logits), 1)], dim=1)


def bench_control(params: Params, data_dir: Path, pairs_per_house: int = 100) -> dict[str, Any]:
    """Success within the budget on the test houses: ours, SB3's A2C and a random policy."""
    try:
        from stable_baselines3 import A2C
        from stable_baselines3.common.vec_env import DummyVecEnv
    except ImportError as exc:
        raise InputError("ptm bench control needs stable-baselines3: pip install -e '.[rl]'") from exc
    training, views = params.training, params.networks.c_directions  # the env's views per panorama
    _, train_houses = control_houses(params, data_dir, "train")
    steps = training.c.actor_critic.updates * training.c.actor_critic.rollout_steps * training.c.envs
    vec = DummyVecEnv(
        [
            lambda index=index: LocalControlEnv(params, train_houses, True, seed=params.seed + index)
            for index in range(training.c.envs)
        ]
    )
    started = time.perf_counter()
    agent = A2C(
        "MlpPolicy",
        vec,
        n_steps=training.c.actor_critic.rollout_steps,
        gamma=training.c.actor_critic.gamma,
        ent_coef=training.c.actor_critic.entropy,
        seed=params.seed,
        device="cpu",
        verbose=0,
    )
    agent.learn(total_timesteps=steps)
    sb3_seconds = time.perf_counter() - started
    names, houses = control_houses(params, data_dir, "test")
    truths = load_truths(params, data_dir, names)
    pairs = draw_pairs(params, houses, names, pairs_per_house, training.c.max_distance_m, salt=59)
    tasks = PairTasks(params, houses, truths, pairs, training.c.budget_steps, True)
    generator = torch.Generator().manual_seed(params.seed)

    def sb3_logits(flat: torch.Tensor) -> torch.Tensor:
        return agent.policy.get_distribution(flat).distribution.logits.detach()

    policies = {
        "ours": load_weights(weights_path(data_dir, "c"), "c", PairModule),
        "sb3_a2c": PolicyAdapter(sb3_logits, views),
        "random": PolicyAdapter(lambda flat: torch.rand(len(flat), 3, generator=generator), views),
    }
    success = {
        name: float(
            # a PolicyAdapter has what run_pairs uses of C: eval(), hparams.views and the forward pass
            run_pairs(tasks, cast(PairModule, policy), desc=None)["reached"].mean()
        )
        for name, policy in policies.items()
    }
    return {
        "success": success,
        "pairs": len(pairs),
        "sb3_env_steps": steps,
        "sb3_train_seconds": sb3_seconds,
        "straight_m_max": training.c.max_distance_m,
        "budget_steps": training.c.budget_steps,
        "ours_over_sb3": success["ours"] / max(success["sb3_a2c"], 1e-9),
    }
