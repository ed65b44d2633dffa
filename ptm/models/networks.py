"""The paper's networks (section 4.1) as plain torch modules: the view encoder and the heads.

A panorama enters as its network views (four 120-degree crops, 90 degrees apart). The 5-layer CNN
encoder turns each view into an embedding; the heads take concatenated embeddings:
- C: [4 views now; 4 views of the target; their directions compared; pose hint] -> 4 FC layers with batch
  norm -> 3 action logits and one value (`ControlHead`);
- L: the same trunk without the pose -> one logit, over a comparison of the two panoramas (`ComparisonHead`);
- R: [4 views of one panorama at candidate rotations; the front view of the other; round] -> 4 logits;
- SPTM's retrieval and locomotion networks: [front view now; front view of the other] -> 1 or 3 logits.
Localization over N vertices needs one encoder pass, not N: each vertex's panorama is encoded once and
its part kept (C's and SPTM's first layer splits, W [e_cur; e_v] = W1 e_cur + W2 e_v, so W2 e_v is kept
per vertex, `PairHead.split_first`; L keeps each vertex's unit directions and descriptor).
"""

from __future__ import annotations

from typing import cast

import numpy as np
import torch
from torch import nn

from ptm.errors import InputError
from ptm.models.lockstep import product


class ViewEncoder(nn.Module):
    """Five convolutions (stride 2) and a linear layer: (B, 3, S, S) uint8-range images -> (B, embedding)."""

    def __init__(self, embedding: int = 1024, width: int = 32) -> None:
        super().__init__()
        channels = [3, width, width * 2, width * 4, width * 4, width * 8]
        layers: list[nn.Module] = []
        for c_in, c_out in zip(channels, channels[1:]):
            layers += [nn.Conv2d(c_in, c_out, 3, stride=2, padding=1), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True)]
        self.convs = nn.Sequential(*layers)
        self.pool = nn.AdaptiveAvgPool2d(2)
        self.project = nn.Linear(channels[-1] * 4, embedding)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """Embeddings of a batch of views (run channels-last: about 1.5 times faster on CPU, same values to
        float rounding)."""
        scaled = (images.float() / 255.0).contiguous(memory_format=torch.channels_last)
        return self.project(self.pool(self.convs(scaled)).flatten(1))

    def example_inputs(self, view_size: int) -> tuple[torch.Tensor, ...]:
        """Two black views of `view_size` pixels, to trace it with (`ptm.tracking.models`)."""
        return (torch.zeros(2, 3, view_size, view_size, dtype=torch.uint8),)


def fc_trunk(hidden: int, outputs: int) -> nn.Sequential:
    """Layers 2-4 of a head (batch norm and ReLU after each hidden layer); layer 1 is the caller's."""
    return nn.Sequential(
        nn.BatchNorm1d(hidden),
        nn.ReLU(inplace=True),
        nn.Linear(hidden, hidden),
        nn.BatchNorm1d(hidden),
        nn.ReLU(inplace=True),
        nn.Linear(hidden, hidden),
        nn.BatchNorm1d(hidden),
        nn.ReLU(inplace=True),
        nn.Linear(hidden, outputs),
    )


class ControlHead(nn.Module):
    """C's four fully connected layers over the paper's inputs and a comparison of the two panoramas.

    Each panorama enters as `directions` evenly spaced view embeddings (index 0 at its heading, then
    clockwise); the paper's four network views are every (directions / 4)-th of them. The first layer takes
    [A's four network views; B's four (both with `raw`); the cosine of every (A direction, B direction)
    pair; the hint]. The cosine matrix is our addition: it tells C which of its directions look like which
    of the target's (where their views align, and so where the target lies), which raw concatenated views
    leave the trunk to discover and which the paper's C, trained on them, did not learn here. With
    `depth_bins`, it also takes A's free distances: a linear layer shared by A's directions reads
    `depth_bins` log free distances from each direction's embedding (trained against ray-cast labels beside
    the policy), so that where C can drive enters the trunk in a form no training house's look shapes.
    """

    def __init__(
        self,
        directions: int,
        embedding: int,
        outputs: int,
        extra: int = 0,
        hidden: int = 512,
        raw: bool = True,
        depth_bins: int = 0,
    ) -> None:
        super().__init__()
        if directions % 4:
            raise InputError(f"C: {directions} directions per panorama, expected a multiple of 4 (its network views)")
        self.directions, self.extra, self.raw = directions, extra, raw
        self.depth = nn.Linear(embedding, depth_bins) if depth_bins else None
        self.first = nn.Linear(8 * embedding * raw + directions * directions + directions * depth_bins + extra, hidden)
        self.rest = fc_trunk(hidden, outputs)

    def free_distances(self, a: torch.Tensor) -> torch.Tensor:
        """(B, directions, depth_bins) log free distances that the shared linear layer reads from A's directions."""
        return cast(nn.Linear, self.depth)(a)  # called only on a head built with depth_bins

    def features(self, a: torch.Tensor, b: torch.Tensor, extra: torch.Tensor | None = None) -> torch.Tensor:
        """The first layer's input for (B, directions, D) direction embeddings of A and B (and the extra input)."""
        step = self.directions // 4
        cosines = nn.functional.normalize(a, dim=2) @ nn.functional.normalize(b, dim=2).transpose(1, 2)
        parts = ([a[:, ::step].flatten(1), b[:, ::step].flatten(1)] if self.raw else []) + [cosines.flatten(1)]
        if self.depth is not None:
            parts.append(self.free_distances(a).flatten(1))
        # a head with an extra input is always called with it
        return torch.cat(parts + ([cast(torch.Tensor, extra)] if self.extra else []), dim=1)

    def forward(self, a: torch.Tensor, b: torch.Tensor, extra: torch.Tensor | None = None) -> torch.Tensor:
        """Logits (B, outputs)."""
        return self.rest(self.first(self.features(a, b, extra)))


def siamese_features(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(B, W) and (B, W) -> (B, 4 W): [a; b; a * b; |a - b|], the pair features of a siamese network's top (R's
    rounds compare their views the same way)."""
    return torch.cat([a, b, a * b, (a - b).abs()], dim=1)


class PairHead(nn.Module):
    """Four fully connected layers over [views of A; views of B (; extra)] -> `outputs` logits; with `siamese`,
    over `siamese_features` of the two (and the extra)."""

    def __init__(
        self, views: int, embedding: int, outputs: int, extra: int = 0, hidden: int = 512, siamese: bool = False
    ) -> None:
        super().__init__()
        self.views, self.embedding, self.extra, self.siamese = views, embedding, extra, siamese
        self.first = nn.Linear((4 if siamese else 2) * views * embedding + extra, hidden)
        self.rest = fc_trunk(hidden, outputs)

    def forward(self, a: torch.Tensor, b: torch.Tensor, extra: torch.Tensor | None = None) -> torch.Tensor:
        """Logits for pairs: a and b are (B, views, embedding) or (B, views * embedding)."""
        pair = (
            siamese_features(a.flatten(1), b.flatten(1)) if self.siamese else torch.cat([a.flatten(1), b.flatten(1)], 1)
        )
        parts = [pair] + ([extra] if extra is not None else [])
        return self.rest(self.first(torch.cat(parts, dim=1)))

    def split_first(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The first layer's weight halves acting on A and on B."""
        width = self.views * self.embedding
        return self.first.weight[:, :width], self.first.weight[:, width : 2 * width]


def panorama_descriptor(views: torch.Tensor) -> torch.Tensor:
    """(B, K, D) embeddings of K evenly spaced directions of each panorama -> (B, D) unit mean, which the
    agent's heading does not change (to within one direction's spacing)."""
    return nn.functional.normalize(views.mean(1), dim=1)


def alignment_features(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Two panoramas' K direction embeddings (B, K, D) compared by cosines alone -> (B, 4 K + 1); either may
    have batch 1.

    With C the matrix of cosines between A's direction k and B's direction j: the mean cosine at each of the
    K rotations of B against A, sorted; the K cosines at the best rotation, from A's heading on; the
    cosine of the two `panorama_descriptor`s; the best cosine of each of A's directions anywhere in B, and
    of each of B's in A, each sorted. Turning B's panorama leaves them unchanged; turning A's only rolls
    the best rotation's cosines (where A faces matters to a controller starting there).
    """
    count = a.shape[1]
    cosines = nn.functional.normalize(a, dim=2) @ nn.functional.normalize(b, dim=2).transpose(1, 2)
    directions = torch.arange(count)
    by_rotation = cosines[:, directions[None, :], (directions[:, None] + directions[None, :]) % count]  # [s, k]
    profile = by_rotation.mean(2)
    at_best = by_rotation.gather(1, profile.argmax(1)[:, None, None].expand(-1, 1, count))[:, 0]  # free batch size
    descriptors = (panorama_descriptor(a) * panorama_descriptor(b)).sum(1, keepdim=True)
    best_in_b, best_in_a = cosines.amax(2).sort(1).values, cosines.amax(1).sort(1).values
    return torch.cat([profile.sort(1, descending=True).values, at_best, descriptors, best_in_b, best_in_a], dim=1)


class ComparisonHead(nn.Module):
    """L's four fully connected layers over `alignment_features` of the two panoramas' K directions.

    Our departure from "the same trunk" on the eight raw views: fed the raw views, the trunk fits the
    training houses' appearance and, on unseen houses, ranks pairs by nearness worse than the plain
    cosine of the descriptors does (docs/choices.md). Cosines alone carry no house's look, only how
    alike the two places are direction by direction, which is what tells a near pair from a far one.
    """

    def __init__(self, directions: int, outputs: int, hidden: int = 512) -> None:
        super().__init__()
        self.first = nn.Linear(4 * directions + 1, hidden)
        self.rest = fc_trunk(hidden, outputs)

    def forward(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """Logits for pairs of (B, K, D) direction embeddings."""
        return self.rest(self.first(alignment_features(a, b)))


class RotationHead(nn.Module):
    """R's narrowing step: which of 4 candidate views of A shows what B's front view shows (4 logits).

    Our reading of "stacked, then through FC ended with 4-way softmax": the same four FC layers score
    each stacked (candidate, front) pair, [c; f; c * f; |c - f|; round], and the softmax runs over the
    four scores. Sharing the layers over candidates makes the choice independent of their order and
    learns from a quarter of the samples a head over all five views at once would need.
    """

    def __init__(self, embedding: int, rounds: int, hidden: int = 512) -> None:
        super().__init__()
        self.rounds = rounds
        self.first = nn.Linear(4 * embedding + rounds, hidden)
        self.rest = fc_trunk(hidden, 1)

    def forward(self, candidates: torch.Tensor, front: torch.Tensor, round_index: torch.Tensor) -> torch.Tensor:
        """candidates (B, 4, D), front (B, D), round_index (B,) in [0, rounds)."""
        front = front.unsqueeze(1).expand_as(candidates)
        rounds = nn.functional.one_hot(round_index.long(), self.rounds).float().unsqueeze(1).expand(-1, 4, -1)
        stacked = torch.cat([candidates, front, candidates * front, (candidates - front).abs(), rounds], dim=2)
        return self.rest(self.first(stacked.flatten(0, 1))).reshape(-1, 4)


class FoldedHead:
    """An eval-mode head (its first layer, then `fc_trunk`) as numpy matrices with batch norm folded in.

    In eval mode each batch norm is affine, so it folds into the linear layer before it; navigation
    then calls a few matrix products instead of a dozen torch modules per step. They run in float64, so
    that a row's output does not depend on the rows scored beside it: float32 products differ by up to
    5e-5 with the batch's size, which moved a map's vertex between two experiments that build the same map
    after asking L about different pairs first.
    """

    def __init__(self, first: nn.Linear, rest: nn.Sequential) -> None:
        layers = list(rest)
        weight, bias = first.weight.detach(), first.bias.detach()
        folded = []
        for index in range(0, len(layers) - 1, 3):
            norm, linear = cast(nn.BatchNorm1d, layers[index]), cast(nn.Linear, layers[index + 2])  # fc_trunk's
            # fc_trunk's batch norms track running statistics, so they have them
            mean, var = cast(torch.Tensor, norm.running_mean), cast(torch.Tensor, norm.running_var)
            scale = norm.weight.detach() / torch.sqrt(var + norm.eps)
            folded.append((scale[:, None] * weight, scale * bias + norm.bias.detach() - mean * scale))
            weight, bias = linear.weight.detach(), linear.bias.detach()
        folded.append((weight, bias))
        self.layers = [(w.T.contiguous().numpy().astype(np.float64), b.numpy().astype(np.float64)) for w, b in folded]

    def after_first(self, hidden: np.ndarray) -> np.ndarray:
        """The outputs from the first layer's pre-activation (B, hidden); batched with other tasks' rows in
        lockstep (`ptm.models.lockstep`)."""
        return product((self, "after_first"), self._after_first, hidden)

    def __call__(self, inputs: np.ndarray) -> np.ndarray:
        """The head's outputs for (B, inputs) rows; batched with other tasks' rows in lockstep."""
        return product((self, "call"), self._outputs, inputs)

    def _after_first(self, hidden: np.ndarray) -> np.ndarray:
        out = np.maximum(hidden, 0.0)
        for number, (weight, bias) in enumerate(self.layers[1:], start=1):
            out = out @ weight + bias
            if number < len(self.layers) - 1:
                np.maximum(out, 0.0, out=out)
        return out

    def _outputs(self, inputs: np.ndarray) -> np.ndarray:
        weight, bias = self.layers[0]
        return self._after_first(inputs @ weight + bias)
