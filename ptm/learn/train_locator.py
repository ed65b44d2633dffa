"""`ptm train locator`: C's visual fix, a head that places a target in sight from the two panoramas.

The local oracle C navigates because, once its target is in line of sight and close, it knows where the
target is and stops trusting a hint that is off by the last arrival's error (`ptm diagnose nav-trace`
shows both). The learned C's own trunk does not learn that from four training houses; this head does,
supervised: on sighted pairs of lattice nodes of the training houses (`ptm.learn.locator_pairs`), the
target's panorama read at the agent's heading (as R's estimate of the rotation between them turns it),
it regresses the target's position in the agent's frame; on pairs as near with a wall between them it
learns to say the target is not in sight (a visibility logit), so that the fix leaves the hint alone there.
The validation houses pick the epoch kept.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytorch_lightning as pl
import torch
from torch import nn
from torch.utils.data import DataLoader, TensorDataset

from ptm.config import Params
from ptm.learn.fitting import finish, fit, last_metrics
from ptm.learn.locator_pairs import hidden_pairs, house_pairs, sighted_split
from ptm.models.trained import locator_head


class LocatorModule(pl.LightningModule):
    """Whether a target is in sight, and where it lies (x, y in the agent's frame), from `directions` view
    embeddings of each panorama, the target's read at the agent's heading: outputs (x, y, visibility logit)."""

    network = "locator"

    def __init__(self, directions: int, embedding: int, hidden: int, learning_rate: float) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.head = locator_head(self.hparams)

    def forward(self, agents: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """(B, 3): position and visibility logit from (B, directions, D) embeddings of the agent's and the
        aligned target's panorama."""
        return self.head(agents, targets)

    def example_inputs(self, view_size: int) -> tuple[torch.Tensor, ...]:
        """Two samples' agent and target embeddings, to trace `forward` with (`view_size` is not used)."""
        shape = (2, self.hparams["directions"], self.hparams["embedding"])
        return torch.zeros(shape), torch.zeros(shape)

    def _step(self, batch: list[torch.Tensor], stage: str) -> torch.Tensor:
        agents, targets, where, visible = batch
        out = self(agents, targets)
        seen = visible > 0.5
        placed = nn.functional.smooth_l1_loss(out[seen, :2], where[seen]) if seen.any() else out.sum() * 0.0
        loss = placed + nn.functional.binary_cross_entropy_with_logits(out[:, 2], visible)
        self.log(f"{stage}_loss", loss, prog_bar=True, on_epoch=True, on_step=False)
        if seen.any():
            self.log(f"{stage}_error_m", (out[seen, :2] - where[seen]).norm(dim=1).mean(), on_epoch=True, on_step=False)
        self.log(f"{stage}_visibility_accuracy", ((out[:, 2] > 0) == seen).float().mean(), on_epoch=True, on_step=False)
        return loss

    def training_step(self, batch: list[torch.Tensor], batch_index: int) -> torch.Tensor:
        """Smooth L1 between the placed and the true position of targets in sight, and the visibility's
        cross-entropy on every pair."""
        return self._step(batch, "train")

    def validation_step(self, batch: list[torch.Tensor], batch_index: int) -> None:
        """Held-out loss and mean position error."""
        self._step(batch, "val")

    def configure_optimizers(self) -> torch.optim.Optimizer:
        """Adam at the params' learning rate."""
        return torch.optim.Adam(self.parameters(), lr=self.hparams["learning_rate"])


class LocatorData(pl.LightningDataModule):
    """Sighted pairs of the training houses (shuffled, seeded) and of the validation houses (in order)."""

    def __init__(self, train: list[torch.Tensor], validation: list[torch.Tensor], batch_size: int, seed: int) -> None:
        super().__init__()
        self.train, self.validation, self.batch_size, self.seed = train, validation, batch_size, seed

    def train_dataloader(self) -> DataLoader:
        """Shuffled, seeded, last partial batch dropped (batch norm needs two samples)."""
        generator = torch.Generator().manual_seed(self.seed)
        return DataLoader(
            TensorDataset(*self.train), self.batch_size, shuffle=True, drop_last=True, generator=generator
        )

    def val_dataloader(self) -> DataLoader:
        """The validation houses' pairs in order."""
        return DataLoader(TensorDataset(*self.validation), self.batch_size)


def fix_pairs(params: Params, data_dir: Path, split: str, per_house: int, seed: int) -> list[torch.Tensor]:
    """A split's pairs for the locator: `per_house` sighted ones and half as many with a wall between (their
    position unused): agents, targets, where, visible."""
    sighted = sighted_split(params, data_dir, split, per_house, seed, aligned=True)
    directions = params.networks.c_directions
    hidden = house_pairs(
        params,
        data_dir,
        split,
        seed + 1,
        lambda table, truth, rng: hidden_pairs(table, truth, max(1, per_house // 2), directions, rng),
    )
    return [
        torch.cat([sighted[0], hidden[0]]),
        torch.cat([sighted[1], hidden[1]]),
        torch.cat([sighted[2], torch.zeros(len(hidden[0]), 2)]),
        torch.cat([torch.ones(len(sighted[0])), torch.zeros(len(hidden[0]))]),
    ]


def train_locator_network(params: Params, data_dir: Path) -> dict[str, Any]:
    """The locator on the training houses' pairs, its epoch chosen on the validation houses'."""
    training = params.training
    pairs = training.locator.pairs_per_house
    train = fix_pairs(params, data_dir, "train", pairs, params.seed)
    validation = fix_pairs(params, data_dir, "val", max(1, pairs // 4), params.seed + 2)
    module = LocatorModule(
        params.networks.c_directions, train[0].shape[2], params.networks.hidden, training.learning_rate
    )
    data = LocatorData(train, validation, training.batch_size, params.seed)
    trainer = fit(params, data_dir, "locator", module, data, max_epochs=training.locator.epochs)
    summary = {
        "network": "locator",
        "pairs": {"train": len(train[0]), "validation": len(validation[0]), "hidden_train": int((train[3] == 0).sum())},
        "epochs": training.locator.epochs,
        **last_metrics(trainer),
    }
    return finish(params, data_dir, "locator", module, dict(module.hparams), summary, trainer)
