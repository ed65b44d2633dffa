"""Where the heads' inputs come from: cached embeddings (frozen encoder) or pixels (encoder trained end to end).

A training sample names its views as (house, node, direction bin) triples; a `ViewSource` turns a batch
of them into a tensor: (B, K, D) float embeddings from the cache, or (B, K, 3, S, S) uint8 views cut
from the observation store for a head that carries its own encoder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from ptm.data.obs_store import ObservationStore
from ptm.learn.embeddings import EmbeddingTable, to_tensor
from ptm.sim.camera import ViewCutter, roll


class ViewSource(Protocol):
    """Batches of views by (house, node, bin)."""

    def gather(self, requests: np.ndarray) -> torch.Tensor:
        """requests (B, K, 3) int [house, node, bin] -> (B, K, D) or (B, K, 3, S, S)."""


@dataclass
class CachedViews:
    """Views from the embedding caches of several houses (house = position in `tables`)."""

    tables: list[EmbeddingTable]

    def __post_init__(self) -> None:
        self._offsets = np.cumsum([0] + [len(table.embeddings) for table in self.tables])[:-1]
        self._all = np.concatenate([table.embeddings for table in self.tables])

    def gather(self, requests: np.ndarray) -> torch.Tensor:
        """(B, K, D) float32 embeddings."""
        nodes = self._offsets[requests[..., 0]] + requests[..., 1]
        return torch.from_numpy(self._all[nodes, requests[..., 2]].astype(np.float32))


@dataclass
class ViewDepths:
    """Depth labels of views by (house, node, bin), from each house's `view_depth_table` (house = position)."""

    tables: list[np.ndarray]  # (nodes, bins, depth_bins) log free distances per house

    def gather(self, requests: np.ndarray) -> torch.Tensor:
        """requests (B, K, 3) -> (B, K, depth_bins) float32."""
        out = np.empty((*requests.shape[:-1], self.tables[0].shape[2]), np.float32)
        for house in np.unique(requests[..., 0]):
            chosen = requests[..., 0] == house
            out[chosen] = self.tables[int(house)][requests[..., 1][chosen], requests[..., 2][chosen]]
        return torch.from_numpy(out)


@dataclass
class PixelViews:
    """Views cut from the observation stores (for end-to-end training)."""

    stores: list[ObservationStore]
    cutter: ViewCutter
    bins: int

    def gather(self, requests: np.ndarray) -> torch.Tensor:
        """(B, K, 3, S, S) uint8 front views at each requested direction."""
        flat = requests.reshape(-1, 3)
        views = np.stack(
            [
                self.cutter.front(
                    roll(self.stores[house].panorama(int(node)), 2 * math.pi * int(direction) / self.bins)
                )
                for house, node, direction in flat
            ]
        )
        return to_tensor(views).reshape(*requests.shape[:-1], *to_tensor(views[:1]).shape[1:])
