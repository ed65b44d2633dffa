"""The networks as LightningModules, and one LightningDataModule for samples given as view requests.

Every module takes its views as embeddings (frozen, cached encoder) or as pixels; with `end_to_end`
it carries a `ViewEncoder` of its own and trains through it. Modules record `network` in their hyper-
parameters, so a checkpoint says which network it holds.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any, cast

import numpy as np
import pytorch_lightning as pl
import torch
from pytorch_lightning.utilities import AttributeDict
from torch import nn
from torch.utils.data import DataLoader, Dataset

from ptm.errors import InputError
from ptm.learn.samples import Samples
from ptm.learn.views import ViewSource
from ptm.models.inputs import POSE_FEATURES
from ptm.models.networks import ComparisonHead, ControlHead, ViewEncoder
from ptm.models.trained import pair_head, pair_logits, rotation_head

R_VIEWS = 5  # an R sample's views: A's four candidates, then B's front view
REACH_VIEWS = 4  # the encoder's reach task: each panorama of the pair as its four network views
GREY_SHARE = 0.3  # augmentation: the share of views turned grey


class SamplesDataModule(pl.LightningDataModule):
    """Train / validation batches of `Samples`, views gathered from a `ViewSource` per batch."""

    def __init__(
        self,
        samples: Samples,
        source: ViewSource,
        batch_size: int,
        validation: Samples | None = None,
        seed: int = 0,
        validation_source: ViewSource | None = None,
    ) -> None:
        super().__init__()
        self.samples, self.validation, self.source = samples, validation, source
        self.validation_source = validation_source or source
        self.batch_size, self.seed = batch_size, seed

    @staticmethod
    def _batch(samples: Samples, source: ViewSource, depths: ViewSource | None = None):
        """A collate function; with `depths`, each batch also holds the first observation's views' depth labels."""

        def collate(indices: list[int]) -> dict[str, torch.Tensor]:
            chosen = np.asarray(indices)
            requests = samples.requests[chosen]
            batch = {
                "views": source.gather(requests),
                "extra": torch.from_numpy(samples.extra[chosen]),
                "label": torch.from_numpy(samples.labels[chosen]),
                "round": torch.from_numpy(samples.rounds[chosen]),
            }
            if depths is not None:
                batch["depth"] = depths.gather(requests[:, : requests.shape[1] // 2])
            return batch

        return collate

    def train_dataloader(self) -> DataLoader:
        """Shuffled, seeded, last partial batch dropped (batch norm needs two samples)."""
        generator = torch.Generator().manual_seed(self.seed)
        return DataLoader(
            cast(Dataset[int], range(len(self.samples))),  # a sequence of sample indices serves as a dataset
            batch_size=self.batch_size,
            shuffle=True,
            drop_last=True,
            collate_fn=self._batch(self.samples, self.source),
            generator=generator,
        )

    def val_dataloader(self) -> DataLoader | list:
        """Held-out samples in order (none: no validation)."""
        if self.validation is None:
            return []
        return DataLoader(
            cast(Dataset[int], range(len(self.validation))),
            batch_size=self.batch_size,
            collate_fn=self._batch(self.validation, self.validation_source),
        )


class ViewsModule(pl.LightningModule):
    """Shared parts: the optional own encoder and the optimizer."""

    network = "views"

    def __init__(self, embedding: int, encoder_width: int, end_to_end: bool, learning_rate: float) -> None:
        super().__init__()
        self.encoder = ViewEncoder(embedding, encoder_width) if end_to_end else None

    def embed(self, views: torch.Tensor, augment: bool = False) -> torch.Tensor:
        """(B, K, D) embeddings: cached ones as they are, pixels (B, K, 3, S, S) through the encoder.

        `augment` (training only) jitters each view's colour (gain 0.7-1.3 and offset +-20 per channel), then
        shuffles its channels and turns `GREY_SHARE` of the views grey, so the encoder cannot lean on the
        training houses' colours (with four training houses, only the shuffle let its depth task carry over
        to unseen houses: docs/choices.md).
        """
        if views.dtype != torch.uint8:
            return views
        if self.encoder is None:
            raise InputError(f"{self.network}: got pixels but has no encoder (training.encoder: frozen)")
        images = views.flatten(0, 1).float()
        if augment:
            gain = torch.empty(len(images), 3, 1, 1, device=images.device).uniform_(0.7, 1.3)
            offset = torch.empty(len(images), 3, 1, 1, device=images.device).uniform_(-20.0, 20.0)
            images = (images * gain + offset).clamp(0.0, 255.0)
            order = torch.argsort(torch.rand(len(images), 3, device=images.device), dim=1)
            images = images.gather(1, order[:, :, None, None].expand_as(images))
            grey = torch.rand(len(images), 1, 1, 1, device=images.device) < GREY_SHARE
            images = torch.where(grey, images.mean(1, keepdim=True).expand_as(images), images)
        return self.encoder(images).reshape(views.shape[0], views.shape[1], -1)

    def configure_optimizers(self) -> torch.optim.Optimizer:
        """Adam at the params' learning rate."""
        return torch.optim.Adam(self.parameters(), lr=cast(AttributeDict, self.hparams).learning_rate)

    def example_views(self, count: int, view_size: int) -> torch.Tensor:
        """Two samples of `count` views as `forward` takes them: pixels with an encoder, else embeddings."""
        if self.encoder is not None:
            return torch.zeros(2, count, 3, view_size, view_size, dtype=torch.uint8)
        return torch.zeros(2, count, cast(AttributeDict, self.hparams).embedding)

    def _log_step(self, stage: str, loss: torch.Tensor, accuracy: torch.Tensor) -> None:
        self.log(f"{stage}_loss", loss, prog_bar=True, on_epoch=True, on_step=stage == "train")
        self.log(f"{stage}_accuracy", accuracy, prog_bar=True, on_epoch=True, on_step=False)


@dataclass(frozen=True)
class RotationSpec:
    """R's hyperparameters (`RotationModule`; its checkpoint records them by these names)."""

    embedding: int
    hidden: int
    rounds: int
    bins: int
    encoder_width: int = 16
    end_to_end: bool = False
    learning_rate: float = 1e-3
    contrastive: float = 0.0
    augment: bool = False
    temperature: float = 0.1
    matched_views: int = 1
    reach: float = 0.0
    depth: float = 0.0
    depth_bins: int = 8


@dataclass(frozen=True)
class PairSpec:
    """A pair head's hyperparameters (`PairModule`; its checkpoint records them by these names)."""

    network: str
    views: int
    embedding: int
    hidden: int
    outputs: int
    pose: bool = False
    encoder_width: int = 16
    end_to_end: bool = False
    learning_rate: float = 1e-3
    compare: bool = False
    control: bool = False
    raw_views: bool = True
    depth: float = 0.0
    depth_bins: int = 8
    siamese: bool = False
    augment: bool = False


class RotationModule(ViewsModule):
    """R (section 4.1.3): one narrowing round as a 4-way choice; `estimate` runs all rounds.

    It trains on the paper's rounds (A's four candidates against B's front view); `matched_views` is
    how many of B's views `ptm.models.learned.LearnedRotation` matches each round when it estimates.
    With `reach` above 0 (the encoder's training), each sample also carries a lattice pair's two
    panoramas (four network views each, after R's five) and their soft label (`extra`), and a
    `ComparisonHead` learns L's pretraining curve on them beside R's task, weighted by `reach`.
    With `depth` above 0, `extra` ends with R's five views' log free distances (`depth_bins` bearings
    each, `ptm.learn.samples.view_depths`) and a linear head predicts them from each view's embedding,
    so the embedding carries where the walls are (Mirowski et al., 2017's auxiliary depth).
    """

    network = "R"

    def __init__(self, spec: RotationSpec) -> None:
        super().__init__(spec.embedding, spec.encoder_width, spec.end_to_end, spec.learning_rate)
        if spec.matched_views < 1 or spec.bins % spec.matched_views:
            raise InputError(
                f"R: matched_views {spec.matched_views} must be at least 1 and divide its {spec.bins} bins"
            )
        self.save_hyperparameters(asdict(spec))
        self.head = rotation_head(self.hparams)
        self.reach_head = ComparisonHead(REACH_VIEWS, 1, spec.hidden) if spec.reach > 0 else None
        self.depth_head = nn.Linear(spec.embedding, spec.depth_bins) if spec.depth > 0 else None

    @classmethod
    def from_hparams(cls, hparams: Mapping[str, Any]) -> RotationModule:
        """The module a checkpoint's hyperparameters describe."""
        return cls(RotationSpec(**hparams))

    def forward(self, views: torch.Tensor, round_index: torch.Tensor) -> torch.Tensor:
        """Logits (B, 4) from views (B, 5, ...): four candidates of A, then B's front view."""
        embedded = self.embed(views)
        return self.head(embedded[:, :4], embedded[:, 4], round_index)

    def example_inputs(self, view_size: int) -> tuple[torch.Tensor, ...]:
        """`forward`'s inputs for two samples, to trace it with (`ptm.tracking.models`)."""
        return self.example_views(R_VIEWS, view_size), torch.zeros(2, dtype=torch.long)

    def _step(self, batch: dict[str, torch.Tensor], stage: str) -> torch.Tensor:
        hparams = cast(AttributeDict, self.hparams)
        embedded = self.embed(batch["views"], augment=hparams.augment and stage == "train")
        logits = self.head(embedded[:, :4], embedded[:, 4], batch["round"])
        loss = nn.functional.cross_entropy(logits, batch["label"])
        reach_columns = 1 if self.reach_head is not None else 0
        if self.reach_head is not None:
            loss = loss + hparams.reach * self._reach_loss(embedded, batch["extra"][:, :reach_columns], stage)
        if self.depth_head is not None:
            loss = loss + hparams.depth * self._depth_loss(embedded, batch["extra"][:, reach_columns:], stage)
        if hparams.contrastive > 0:
            matching = embedded[torch.arange(len(embedded)), batch["label"]]
            similarity = nn.functional.normalize(embedded[:, 4], dim=1) @ nn.functional.normalize(matching, dim=1).T
            contrast = nn.functional.cross_entropy(
                similarity / hparams.temperature, torch.arange(len(embedded), device=similarity.device)
            )
            self.log(f"{stage}_contrastive_loss", contrast, on_epoch=True, on_step=False)
            loss = loss + hparams.contrastive * contrast
        self._log_step(stage, loss, (logits.argmax(1) == batch["label"]).float().mean())
        return loss

    def _reach_loss(self, embedded: torch.Tensor, labels: torch.Tensor, stage: str) -> torch.Tensor:
        """Binary cross-entropy of the comparison head on the lattice pair after R's views, against its soft label."""
        if embedded.shape[1] != R_VIEWS + 2 * REACH_VIEWS or labels.shape[1] != 1:
            raise InputError(
                f"R with reach > 0: got {embedded.shape[1]} views and {labels.shape[1]} extra values per "
                f"sample, expected {R_VIEWS} + 2 x {REACH_VIEWS} views and one soft label"
            )
        pair = embedded[:, R_VIEWS:]
        reach_head = cast(ComparisonHead, self.reach_head)  # `_step` asks for this loss only with a reach head
        logits = reach_head(pair[:, :REACH_VIEWS], pair[:, REACH_VIEWS:])[:, 0]
        reach_loss = nn.functional.binary_cross_entropy_with_logits(logits, labels[:, 0])
        self.log(f"{stage}_reach_loss", reach_loss, on_epoch=True, on_step=False)
        return reach_loss

    def _depth_loss(self, embedded: torch.Tensor, labels: torch.Tensor, stage: str) -> torch.Tensor:
        """Mean squared error of the linear depth head on R's five views, against their log free distances."""
        bins = cast(AttributeDict, self.hparams).depth_bins
        if labels.shape[1] != R_VIEWS * bins:
            raise InputError(
                f"R with depth > 0: got {labels.shape[1]} depth labels per sample, expected "
                f"{R_VIEWS} views x {bins} bearings"
            )
        depth_head = cast(nn.Linear, self.depth_head)  # `_step` asks for this loss only with a depth head
        predicted = depth_head(embedded[:, :R_VIEWS])
        depth_loss = nn.functional.mse_loss(predicted, labels.reshape(-1, R_VIEWS, bins))
        self.log(f"{stage}_depth_loss", depth_loss, on_epoch=True, on_step=False)
        return depth_loss

    def training_step(self, batch: dict[str, torch.Tensor], batch_index: int) -> torch.Tensor:
        """Cross-entropy of the round's choice (with `reach`, plus the lattice pair's binary cross-entropy; with
        `depth`, plus the views' depth error)."""
        return self._step(batch, "train")

    def validation_step(self, batch: dict[str, torch.Tensor], batch_index: int) -> None:
        """Held-out loss and accuracy."""
        self._step(batch, "val")


class PairModule(ViewsModule):
    """A pair head over two observations' views: L (one logit), SPTM's nets, or C's policy and value.

    With `compare`, the head is a `ComparisonHead` over the two panoramas' direction cosines (L), and `views`
    counts the evenly spaced directions of each it compares. With `control`, it is C's `ControlHead`
    and `views` counts the directions of each panorama it compares; with `depth` above 0 as well, the head
    reads each current direction's free distances (`depth_bins` bearings) through a linear layer shared by
    the directions, and a batch holding their labels (`depth`) adds their squared error, weighted by `depth`.
    With `siamese` (SPTM's retrieval network), a plain pair head reads `siamese_features` of the two. With
    `augment` (a module with its own encoder), training batches' pixels are jittered as the shared encoder's are
    (`ViewsModule.embed`).
    """

    network = "pair"

    def __init__(self, spec: PairSpec) -> None:
        super().__init__(spec.embedding, spec.encoder_width, spec.end_to_end, spec.learning_rate)
        self.save_hyperparameters(asdict(spec))
        self.network = spec.network
        self.head = pair_head(self.hparams)

    @classmethod
    def from_hparams(cls, hparams: Mapping[str, Any]) -> PairModule:
        """The module a checkpoint's hyperparameters describe."""
        return cls(PairSpec(**hparams))

    def forward(self, views: torch.Tensor, extra: torch.Tensor | None = None) -> torch.Tensor:
        """Logits from views (B, 2 * views, ...): the first observation's, then the other's."""
        return self._head_logits(self.embed(views), extra)

    def _head_logits(self, embedded: torch.Tensor, extra: torch.Tensor | None) -> torch.Tensor:
        return pair_logits(self.head, self.hparams, embedded, extra)

    def output_layer(self) -> nn.Linear:
        """The head's last layer: one row per output (C: its three actions' logits, then the value)."""
        return cast(nn.Linear, cast(nn.Sequential, self.head.rest)[-1])  # every pair head ends in an fc_trunk

    def example_inputs(self, view_size: int) -> tuple[torch.Tensor, ...]:
        """`forward`'s inputs for two samples (the pose hint when it takes one), to trace it with."""
        hparams = cast(AttributeDict, self.hparams)
        views = self.example_views(2 * hparams.views, view_size)
        return (views, torch.zeros(2, POSE_FEATURES)) if hparams.pose else (views,)

    def _step(self, batch: dict[str, torch.Tensor], stage: str) -> torch.Tensor:
        hparams = cast(AttributeDict, self.hparams)
        embedded = self.embed(batch["views"], augment=hparams.augment and stage == "train")
        logits = self._head_logits(embedded, batch["extra"])
        if hparams.outputs == 1:
            loss = nn.functional.binary_cross_entropy_with_logits(logits[:, 0], batch["label"].float())
            accuracy = ((logits[:, 0] > 0) == (batch["label"] > 0.5)).float().mean()  # labels may be soft
        else:
            actions = logits[:, :3]
            loss = nn.functional.cross_entropy(actions, batch["label"])
            accuracy = (actions.argmax(1) == batch["label"]).float().mean()
            if "depth" in batch and hparams.depth > 0:
                loss = loss + hparams.depth * self._depth_loss(embedded, batch["depth"], stage)
        self._log_step(stage, loss, accuracy)
        return loss

    def _depth_loss(self, embedded: torch.Tensor, labels: torch.Tensor, stage: str) -> torch.Tensor:
        """Squared error of C's free-distance layer on the current observation's embedded directions, against their
        labels."""
        head = cast(ControlHead, self.head)  # `_step` asks for this loss only for C with depth > 0
        current = embedded[:, : cast(AttributeDict, self.hparams).views]
        depth_loss = nn.functional.mse_loss(head.free_distances(current), labels)
        self.log(f"{stage}_depth_loss", depth_loss, on_epoch=True, on_step=False)
        return depth_loss

    def training_step(self, batch: dict[str, torch.Tensor], batch_index: int) -> torch.Tensor:
        """Binary cross-entropy (one logit) or cross-entropy over the three actions."""
        return self._step(batch, "train")

    def validation_step(self, batch: dict[str, torch.Tensor], batch_index: int) -> None:
        """Held-out loss and accuracy."""
        self._step(batch, "val")
