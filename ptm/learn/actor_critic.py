"""C trained with actor-critic (section 4.1.1) as a LightningModule driving `LocalControlEnv`s.

Each training step is one advantage actor-critic update: every env runs `rollout_steps` actions sampled
from the policy, returns are discounted rewards (reward = reduction of the distance to the target), the
loss is policy gradient with the value as baseline, plus value regression, minus an entropy bonus. The
policy is a `PairModule` (3 action logits and one value), so the network saved is the same one that
imitation (`ptm.learn.imitation`) trained first.

The mechanics: a task cut by its step budget is not a terminal state, so its return bootstraps from the
value of its last observation (only reaching the target ends a return); the first `critic_warmup` updates
train the value alone, so the policy gradient starts from a baseline that has seen the task; they reach
the head's last layer alone (`PairModule.output_layer`), because C's actions and its value share the
trunk and a warm-up that trained it would move the actions imitation taught (docs/choices.md); the policy
acts and updates in eval mode, so its batch norms use the same statistics in both (imitation's, or, for
a policy trained by actor-critic alone, ones estimated on its first rollout); the trainer clips the
gradient norm (`training.c.actor_critic.grad_clip`).

With validation pairs (`training.c.actor_critic.validation_pairs` on the validation house), every
`training.c.actor_critic.validation_every` updates C drives each of them alone, as Table 5 runs it (`run_pairs`), and logs
`val_success`; the trainer keeps the update with the highest (`ptm.learn.fitting.fit`'s `keep_best`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import cast

import numpy as np
import pytorch_lightning as pl
import torch
from pytorch_lightning.utilities import AttributeDict
from torch.utils.data import DataLoader, Dataset

from ptm.config import ActorCriticParams
from ptm.learn.control_env import LocalControlEnv, split_observation
from ptm.learn.env_group import EnvGroup, restarted
from ptm.learn.modules import PairModule
from ptm.learn.norms import recalibrate_norms
from ptm.learn.rollouts import PairTasks, run_pairs


def step_and_restart(env: LocalControlEnv, action: int) -> tuple[np.ndarray, float, bool, bool, float, np.ndarray]:
    """`env.step(action)` as (observation, reward, terminated, truncated, reached), then the observation C acts
    on next: a new task's first one where the task ended."""
    observation, gained, terminated, truncated, info = env.step(action)
    after = restarted(env) if terminated or truncated else observation
    return observation, gained, terminated, truncated, float(info["reached"]), after


class ActorCriticModule(pl.LightningModule):
    """Advantage actor-critic over a list (or an `EnvGroup`) of envs."""

    def __init__(
        self,
        policy: PairModule,
        envs: Sequence[LocalControlEnv] | EnvGroup,
        schedule: ActorCriticParams,
        learning_rate: float,
        seed: int = 0,
        recalibrate: bool = False,
        validation: PairTasks | None = None,
    ) -> None:
        """`schedule`: `training.c.actor_critic` (its updates, rollout steps, gamma, entropy and critic warm-up; the
        rest is the env's reward and the trainer's clip and validation)."""
        super().__init__()
        self.policy, self.envs, self.validation = policy, EnvGroup.local(envs), validation
        self.updates, self.rollout_steps = schedule.updates, schedule.rollout_steps
        self.gamma, self.entropy, self.critic_warmup = schedule.gamma, schedule.entropy, schedule.critic_warmup
        self.recalibrate, self.learning_rate = recalibrate, learning_rate
        self.save_hyperparameters(
            {
                "updates": self.updates,
                "rollout_steps": self.rollout_steps,
                "gamma": self.gamma,
                "entropy": self.entropy,
                "learning_rate": learning_rate,
                "seed": seed,
                "critic_warmup": self.critic_warmup,
                "recalibrate": recalibrate,
            }
        )
        self._observations = torch.from_numpy(
            np.stack(self.envs.apply(restarted, [(seed + index,) for index in range(len(self.envs))]))
        )
        self._finished: list[float] = []

    def _logits(self, observations: torch.Tensor) -> torch.Tensor:
        views, hint = split_observation(observations, cast(AttributeDict, self.policy.hparams).views)
        return self.policy(views, hint)

    def _rollout(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        states, actions, rewards, dones, carried = [], [], [], [], []
        self.policy.eval()  # and it stays so for the update: acting and updating share the batch norms' statistics
        with torch.no_grad():
            for _ in range(self.rollout_steps):
                logits = self._logits(self._observations)[:, :3]
                action = torch.distributions.Categorical(logits=logits).sample()
                step_rewards, step_dones, following, cut = [], [], [], []
                stepped = self.envs.apply(step_and_restart, [(chosen,) for chosen in action.tolist()])
                for index, (observation, gained, terminated, truncated, reached, after) in enumerate(stepped):
                    if truncated:
                        cut.append((index, observation))
                    if terminated or truncated:
                        self._finished.append(reached)
                    step_rewards.append(gained)
                    step_dones.append(float(terminated or truncated))
                    following.append(after)
                beyond = torch.zeros(len(self.envs))
                if cut:  # a time-out is no terminal state: its return goes on as the value of where it stopped
                    last = self._logits(torch.from_numpy(np.stack([observation for _, observation in cut])))[:, 3]
                    beyond[[index for index, _ in cut]] = self.gamma * last
                states.append(self._observations)
                actions.append(action)
                rewards.append(torch.tensor(step_rewards))
                carried.append(beyond)
                dones.append(torch.tensor(step_dones))
                self._observations = torch.from_numpy(np.stack(following))
            bootstrap = self._logits(self._observations)[:, 3]
        returns, running = [], bootstrap
        for reward, beyond, done in zip(reversed(rewards), reversed(carried), reversed(dones)):
            running = reward + beyond + self.gamma * running * (1.0 - done)
            returns.append(running)
        returns.reverse()
        return torch.cat(states), torch.cat(actions), torch.cat(returns).float(), torch.stack(rewards)

    def _train_trunk(self, trained: bool) -> None:
        """Let the updates reach the whole policy, or (during the critic's warm-up) its last layer alone."""
        output = {id(parameter) for parameter in self.policy.output_layer().parameters()}
        for parameter in self.policy.parameters():
            parameter.requires_grad_(trained or id(parameter) in output)

    def on_train_start(self) -> None:
        """Freeze all but the last layer while the critic warms up; with `recalibrate` (a policy no imitation
        trained first), estimate its batch norms' statistics on the states of one rollout before the first
        update, so that acting and updating share meaningful ones."""
        self._train_trunk(self.global_step >= self.critic_warmup)
        if not self.recalibrate or self.global_step > 0:
            return
        recalibrate_norms(self.policy, [self._rollout()[0]], self._logits)  # acts in eval mode, as after a rollout

    def on_train_batch_start(self, batch: torch.Tensor, batch_index: int) -> None:
        """The warm-up's last update done, the updates reach the whole policy."""
        if self.global_step == self.critic_warmup:
            self._train_trunk(True)

    def training_step(self, batch: torch.Tensor, batch_index: int) -> torch.Tensor:
        """One update over a fresh rollout of every env (the value alone during the critic's warm-up)."""
        states, actions, returns, rewards = self._rollout()
        outputs = self._logits(states)
        distribution = torch.distributions.Categorical(logits=outputs[:, :3])
        values = outputs[:, 3]
        advantage = returns - values
        acting = float(self.global_step >= self.critic_warmup)
        policy_loss = -acting * (distribution.log_prob(actions) * advantage.detach()).mean()
        value_loss = advantage.pow(2).mean()
        entropy = distribution.entropy().mean()
        loss = policy_loss + 0.5 * value_loss - acting * self.entropy * entropy
        self.log("train_loss", loss, prog_bar=True)
        self.log("reward_per_step", rewards.mean(), prog_bar=True)
        self.log("entropy", entropy)
        if self._finished:
            self.log("success", float(np.mean(self._finished[-200:])), prog_bar=True)
        return loss

    def validation_step(self, batch: torch.Tensor, batch_index: int) -> None:
        """C alone on every validation pair: `val_success`, the share it reaches."""
        tasks = cast(PairTasks, self.validation)  # Lightning validates only when val_dataloader serves an item
        rows = run_pairs(tasks, self.policy, desc=None)
        self.log("val_success", float(rows["reached"].mean()), prog_bar=True)

    def val_dataloader(self) -> DataLoader | list:
        """One item per validation (none without validation pairs)."""
        return DataLoader(cast(Dataset[int], range(1)), batch_size=1) if self.validation is not None else []

    def train_dataloader(self) -> DataLoader:
        """One item per update."""
        return DataLoader(cast(Dataset[int], range(self.updates)), batch_size=1)  # a sequence serves as a dataset

    def configure_optimizers(self) -> torch.optim.Optimizer:
        """Adam over the policy."""
        return torch.optim.Adam(self.policy.parameters(), lr=self.learning_rate)
