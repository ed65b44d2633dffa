"""Trained networks as inference needs them: a network's head and hyperparameters, read from `weights.pt`.

`ptm.learn` trains each head inside a Lightning module and saves the module's state (`ptm.learn.store`);
navigation, the evaluations and the probes run the head alone on cached embeddings, so they load it here
with plain torch and never import Lightning, whose import alone costs a process several seconds. The head
builders below are the ones the Lightning modules build their heads with, so a checkpoint's `head.`
weights fit the head rebuilt from its hyperparameters.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, cast

import torch
from torch import nn

from ptm.errors import InputError
from ptm.io import ArtifactError
from ptm.models.inputs import POSE_FEATURES
from ptm.models.networks import ComparisonHead, ControlHead, FoldedHead, PairHead, RotationHead

HEAD_PREFIX = "head."  # the head's entries in a module's state dict


def pair_head(hparams: Mapping[str, Any]) -> nn.Module:
    """A pair network's head (L, C or SPTM's) for its hyperparameters (`ptm.learn.modules.PairModule`'s)."""
    network = hparams["network"]
    if hparams["compare"] and (hparams["pose"] or hparams["control"]):
        raise InputError(f"{network}: a comparison head takes no pose input")
    if hparams["depth"] > 0 and not hparams["control"]:
        raise InputError(f"{network}: only C's head reads free distances (depth {hparams['depth']} without control)")
    views, embedding, outputs, hidden = hparams["views"], hparams["embedding"], hparams["outputs"], hparams["hidden"]
    extra = POSE_FEATURES if hparams["pose"] else 0
    if hparams["compare"]:
        return ComparisonHead(views, outputs, hidden)
    if hparams["control"]:
        depth_bins = hparams["depth_bins"] if hparams["depth"] > 0 else 0
        return ControlHead(views, embedding, outputs, extra, hidden, hparams["raw_views"], depth_bins)
    return PairHead(views, embedding, outputs, extra, hidden, bool(hparams.get("siamese", False)))


def rotation_head(hparams: Mapping[str, Any]) -> nn.Module:
    """R's narrowing head for its hyperparameters."""
    return RotationHead(hparams["embedding"], hparams["rounds"], hparams["hidden"])


def locator_head(hparams: Mapping[str, Any]) -> nn.Module:
    """C's visual fix (x, y and a visibility logit from both panoramas' directions) for its hyperparameters."""
    return ControlHead(hparams["directions"], hparams["embedding"], 3, 0, hparams["hidden"], raw=True)


OWN_CACHE_NETWORKS = ("l", "r", "sptm_retrieval", "sptm_locomotion")  # with an encoder of their own, they cache it
HEADS = {  # each network navigation loads, and the builder of its head
    **dict.fromkeys(("c", "c_nohint", "l", "sptm_retrieval", "sptm_locomotion"), pair_head),
    "r": rotation_head,
    "locator": locator_head,
}


def pair_logits(
    head: nn.Module, hparams: Mapping[str, Any], embedded: torch.Tensor, extra: torch.Tensor | None
) -> torch.Tensor:
    """A pair head's logits for (B, 2 x views, D) embeddings: the first observation's views, then the other's."""
    half = hparams["views"]
    if embedded.shape[1] != 2 * half:
        raise InputError(f"{hparams['network']}: got {embedded.shape[1]} views per pair, expected 2 x {half}")
    if hparams["compare"]:
        return head(embedded[:, :half], embedded[:, half:])
    return head(embedded[:, :half], embedded[:, half:], extra if hparams["pose"] else None)


def read_checkpoint(path: Path, network: str) -> dict[str, Any]:
    """The stored {"network", "hparams", "state_dict"} of `network` in `path` (`torch.load(weights_only=True)`);
    a one-line error for a missing, broken or wrong file."""
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"{path}: no such checkpoint (run `ptm train {network}`)")
    try:
        stored = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for truncated or foreign files
        raise ArtifactError(f"{path}: not a readable checkpoint ({type(exc).__name__}: {str(exc)[:120]})") from None
    if not isinstance(stored, dict) or not {"network", "hparams", "state_dict"} <= set(stored):
        raise ArtifactError(f"{path}: not a ptm network checkpoint (expected network, hparams, state_dict)")
    if stored["network"] != network:
        raise ArtifactError(f"{path}: holds network {stored['network']!r}, expected {network!r}")
    return stored


@dataclass
class TrainedHead:
    """A trained network's head in eval mode, with the hyperparameters it was trained with."""

    network: str
    hparams: dict[str, Any]
    head: nn.Module

    def eval(self) -> TrainedHead:
        """The head in inference mode (batch norm on its running statistics); it loads in that mode."""
        self.head.eval()
        return self

    @cached_property
    def folded(self) -> FoldedHead:
        """The head with its batch norms folded in (`FoldedHead`), folded once: a loaded head's weights never
        change, so every wrapper of this network shares one, and episodes in lockstep batch its products."""
        return FoldedHead(cast(nn.Linear, self.head.first), cast(nn.Sequential, self.head.rest))

    def __call__(self, views: torch.Tensor, extra: torch.Tensor | None = None) -> torch.Tensor:
        """A pair network's logits from (B, 2 x views, D) embeddings (and the pose hint when it takes one)."""
        return pair_logits(self.head, self.hparams, views, extra)


def load_head(path: Path, network: str) -> TrainedHead:
    """`network`'s head from its `weights.pt`, without its training-only parts (an R's auxiliary heads)."""
    if network not in HEADS:
        raise InputError(f"{network}: no such network to navigate with (expected one of {', '.join(HEADS)})")
    stored = read_checkpoint(path, network)
    hparams = dict(stored["hparams"])
    if hparams.get("end_to_end") and network not in OWN_CACHE_NETWORKS:
        raise InputError(
            f"{path}: trained end to end (its own encoder); navigating with it needs its encoder's cache, which "
            f"only {', '.join(OWN_CACHE_NETWORKS)} write (C and the locator train on the shared encoder's cache)"
        )
    try:
        head = HEADS[network](hparams)
    except KeyError as missing:
        raise ArtifactError(
            f"{path}: its hyperparameters lack {missing} (retrain with `ptm train {network}`)"
        ) from None
    weights = {
        key[len(HEAD_PREFIX) :]: value for key, value in stored["state_dict"].items() if key.startswith(HEAD_PREFIX)
    }
    try:
        head.load_state_dict(weights)
    except RuntimeError as exc:
        raise ArtifactError(f"{path}: weights do not fit {network}'s head ({str(exc)[:160]})") from None
    return TrainedHead(network, hparams, head.eval())
