"""C imitating the local oracle C (DAgger) before actor-critic: our addition to section 4.1.1.

The teacher is the local oracle C (`ptm.models.oracles.LocalOracleController`): it knows the occupancy
within `oracle.c_sense_m` of itself and sees its target only in line of sight within `oracle.c_sight_m`,
else it follows the hint. That is what C could learn to see in its two panoramas, unlike the full-map
expert, which knows the whole house (imitating that expert made C a hint follower). Each round the envs
run `training.c.imitation.steps` steps; a step is driven by the teacher with probability
`training.c.imitation.mix ** round` and by C otherwise (drawn from its softmax), and every state visited
is labelled with the teacher's action. Each round C trains `training.c.imitation.epochs` passes over every
round's labels so far (cross-entropy), so C learns the teacher's answers in the states its own mistakes
lead to. After each round, C drives `training.c.imitation.validation_steps` steps on the validation
houses alone and the teacher labels them: `val_accuracy` is C's held-out agreement with its teacher on
the states C itself reaches in unseen houses (logged per round, never used to stop or select).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import pytorch_lightning as pl
import torch
from pytorch_lightning.utilities import AttributeDict
from torch.utils.data import DataLoader, Dataset
from tqdm import tqdm

from ptm.config import ImitationParams
from ptm.io import read_npz, write_npz_atomic
from ptm.learn.control_env import LocalControlEnv, split_observation
from ptm.learn.env_group import EnvGroup, restarted
from ptm.learn.modules import PairModule, SamplesDataModule
from ptm.learn.norms import recalibrate_norms
from ptm.learn.samples import Samples, pair_requests
from ptm.learn.views import ViewSource
from ptm.progress import quiet


def taught_step(env: LocalControlEnv, own: int, teacher_drives: bool) -> tuple[int, tuple, np.ndarray]:
    """The teacher's action, the state it labels, and the observation after the step the teacher (or C, with
    `own`) drove: a new task's first one where the task ended."""
    taught = env.teacher_action()
    state = env.state()
    observation, _, terminated, truncated, _ = env.step(taught if teacher_drives else own)
    return taught, state, restarted(env) if terminated or truncated else observation


def collect_round(
    policy: PairModule, envs: Sequence[LocalControlEnv] | EnvGroup, steps: int, teacher_share: float, seed: int
) -> Samples:
    """`steps` env steps (spread over the envs) labelled by the teacher; the teacher drives with `teacher_share`."""
    group = EnvGroup.local(envs)
    rng = np.random.default_rng(seed)
    draws = torch.Generator().manual_seed(seed)
    observations = np.stack(group.apply(restarted, [(int(rng.integers(2**31)),) for _ in range(len(group))]))
    states: list[tuple] = []
    labels: list[int] = []
    policy.eval()
    with tqdm(total=steps, desc=f"imitate (teacher {teacher_share:.2f})", disable=quiet(), leave=False) as bar:
        while len(labels) < steps:
            with torch.no_grad():
                views, hint = split_observation(
                    torch.from_numpy(observations), cast(AttributeDict, policy.hparams).views
                )
                own = torch.multinomial(torch.softmax(policy(views, hint)[:, :3], 1), 1, generator=draws)[:, 0]
            driven = [(int(own[index]), bool(rng.random() < teacher_share)) for index in range(len(group))]
            for index, (taught, state, observation) in enumerate(group.apply(taught_step, driven)):
                states.append(state)
                labels.append(taught)
                observations[index] = observation
            bar.update(len(group))
    policy.train()
    house, node, front, target_node, target_front, hints = (np.array(column) for column in zip(*states))
    requests = pair_requests(house, node, front, target_node, target_front, group.bins, group.directions)
    return Samples(
        requests, hints.astype(np.float32), np.array(labels, dtype=np.int64), np.zeros(len(labels), np.int64)
    )


SAMPLE_ARRAYS = ("requests", "extra", "labels", "rounds")


@dataclass(frozen=True)
class DrivenHouses:
    """Envs a policy drives, with where their observations' views come from and, for a C that reads free
    distances, their depth labels."""

    envs: Sequence[LocalControlEnv] | EnvGroup
    source: ViewSource
    depths: ViewSource | None = None


class ImitationData(SamplesDataModule):
    """DAgger's aggregate: each round first collects its labels with the policy as it is, then serves every
    round's labels so far (the trainer reloads it every `passes` epochs: one round).

    Each round's labels are kept in `folder` (`round-NNN.npz`, written atomically), so a run resumed from
    its checkpoint reads the rounds it had collected instead of losing them.
    """

    def __init__(
        self,
        policy: PairModule,
        driven: DrivenHouses,
        imitation: ImitationParams,
        batch_size: int,
        folder: Path,
        seed: int = 0,
        validation: DrivenHouses | None = None,
    ) -> None:
        """`imitation`: `training.c.imitation` (its steps, mix and epochs per round; `validation` is driven for its
        validation steps after each round)."""
        empty = Samples(
            np.zeros((0, 2, 3), np.int64), np.zeros((0, 3), np.float32), np.zeros(0, np.int64), np.zeros(0, np.int64)
        )
        validation_source = validation.source if validation is not None else None
        super().__init__(empty, driven.source, batch_size, seed=seed, validation_source=validation_source)
        self.policy, self.envs, self.steps, self.mix = policy, driven.envs, imitation.steps, imitation.mix
        self.folder, self.passes = Path(folder), imitation.epochs
        self.validation_envs = validation.envs if validation is not None else []
        self.validation_steps = imitation.validation_steps
        self.depths, self.validation_depths = driven.depths, validation.depths if validation is not None else None
        self.rounds: list[Samples] = []

    def _kept(self, name: str, collect: Callable[[], Samples]) -> Samples:
        """The round kept as `name` in the folder, else collected now and kept."""
        path = self.folder / name
        if path.is_file():
            return Samples(*(read_npz(path, SAMPLE_ARRAYS)[key] for key in SAMPLE_ARRAYS))
        samples = collect()
        self.folder.mkdir(parents=True, exist_ok=True)
        write_npz_atomic(path, {key: getattr(samples, key) for key in SAMPLE_ARRAYS})
        return samples

    def _round(self, number: int) -> Samples:
        return self._kept(
            f"round-{number:03d}.npz",
            lambda: collect_round(self.policy, self.envs, self.steps, self.mix**number, self.seed * 7919 + number),
        )

    def _round_number(self) -> int:
        return self.trainer.current_epoch // self.passes if self.trainer is not None else len(self.rounds)

    def train_dataloader(self) -> DataLoader:
        """The labels of every round so far: the kept ones, then the current round's (collected now if new)."""
        number = self._round_number()
        while len(self.rounds) <= number:
            self.rounds.append(self._round(len(self.rounds)))
        self.samples = Samples.concat(self.rounds)
        return self._shuffled(number)

    def norm_batches(self) -> DataLoader:
        """The current round's training batches again, in its first pass's order: what its batch norms are
        re-estimated on (batches of consecutive steps would hold a few episodes each and understate the
        variances)."""
        return self._shuffled(self._round_number())

    def _shuffled(self, number: int) -> DataLoader:
        """Every round's labels so far, shuffled by a generator of round `number`'s own: one on torch's global
        generator would shift every later draw from it, the actor-critic's actions among them."""
        return DataLoader(
            cast(Dataset[int], range(len(self.samples))),  # a sequence of sample indices serves as a dataset
            batch_size=self.batch_size,
            shuffle=True,
            drop_last=True,
            collate_fn=self._batch(self.samples, self.source, self.depths),
            generator=torch.Generator().manual_seed(self.seed + number),
        )

    def val_dataloader(self) -> DataLoader | list:
        """The teacher's labels on `validation_steps` steps that C drove alone on the validation houses, after
        the current round's training (none without validation envs)."""
        if not self.validation_envs or not self.validation_steps:
            return []
        number = self._round_number()
        held_out = self._kept(
            f"validation-{number:03d}.npz",
            lambda: collect_round(
                self.policy, self.validation_envs, self.validation_steps, 0.0, self.seed * 7919 + 104729 + number
            ),
        )
        return DataLoader(
            cast(Dataset[int], range(len(held_out))),
            batch_size=self.batch_size,
            collate_fn=self._batch(held_out, self.validation_source, self.validation_depths),
        )


class RoundNorms(pl.Callback):
    """After each round's last pass, C's batch norms are re-estimated on every round's labels so far
    (`ptm.learn.norms`): the next round's collection, the held-out check and the saved C then act on
    statistics of the weights they act with, not on a lagging average of earlier ones."""

    def __init__(self, data: ImitationData) -> None:
        self.data = data

    def on_train_batch_end(
        self, trainer: pl.Trainer, pl_module: pl.LightningModule, outputs: Any, batch: Any, batch_idx: int
    ) -> None:
        """Recalibrate after the last batch of a round (before its validation)."""
        if batch_idx + 1 < trainer.num_training_batches or (trainer.current_epoch + 1) % self.data.passes:
            return
        recalibrate_norms(pl_module, self.data.norm_batches(), lambda batch: pl_module(batch["views"], batch["extra"]))
