"""The embedding cache: the frozen encoder's output for every lattice node and view direction.

A panorama's four network views are 120-degree crops centred 90 degrees apart (front, then clockwise),
so the view a heading theta shows as view i is the front view of heading theta - i * 90 degrees. The
cache therefore holds, for each lattice node, the embedding of the front view at `heading_bins`
directions spaced 360 / bins degrees; an observation's four view embeddings are four look-ups. The
heading is rounded to the nearest bin: with 64 bins the added heading error is at most 2.8 degrees.

Layout of `embeddings/<house>.npz`: `embeddings` (nodes, bins, D) float16 and `encoder_sha256`, the
checkpoint the table was computed with, and `store_sha256`, the observation store's `content_digest` (a
table from another encoder or from other panoramas is refused).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from ptm.data.lattice import Lattice
from ptm.data.obs_store import ObservationStore
from ptm.data.observations import Observation
from ptm.io import ArtifactError, read_npz, write_npz_atomic
from ptm.models.inputs import network_view_indices
from ptm.sim.camera import ViewCutter, roll
from ptm.sim.geometry import Pose, wrap_angle


def front_bin(theta: float | np.ndarray, bins: int) -> np.ndarray:
    """The cache bin of a heading (radians): the nearest of `bins` directions."""
    return np.rint(np.asarray(theta) / (2 * math.pi) * bins).astype(np.int64) % bins


def view_bins(front: int, bins: int, views: int) -> np.ndarray:
    """Cache bins of the `views` network views of an observation whose front view is bin `front`."""
    return (front + network_view_indices(bins, views)) % bins


@dataclass
class EmbeddingTable:
    """Cached view embeddings of one house, looked up by pose."""

    lattice: Lattice
    embeddings: np.ndarray  # (nodes, bins, D) float16

    @property
    def bins(self) -> int:
        """View directions per node."""
        return self.embeddings.shape[1]

    def __post_init__(self) -> None:
        bins = self.bins
        self._turns = (np.arange(bins)[:, None] + np.arange(bins)[None, :]) % bins  # row f: bins from f on

    def row_at(self, node: int, front: int) -> np.ndarray:
        """(bins, D) float16: the embeddings of a node's panorama, index 0 at bin `front`, then CCW."""
        return self.embeddings[node][self._turns[front]]

    def _node_front(self, x: float, y: float, theta: float) -> tuple[int, int]:
        """The lattice node nearest (x, y) and the heading's bin (as `front_bin`, for one heading)."""
        return int(self.lattice.nearest(x, y)[0]), round(float(theta) / (2 * math.pi) * self.bins) % self.bins

    def row(self, x: float, y: float, theta: float) -> np.ndarray:
        """`row_at` the lattice node nearest the pose and the heading's bin."""
        return self.row_at(*self._node_front(x, y, theta))

    def lookup(self, x: float, y: float, theta: float, directions: int) -> np.ndarray:
        """(directions, D) float32: the embeddings at `directions` evenly spaced directions of the observation at
        pose (x, y, theta), its heading first, then clockwise (`row`'s entries at `network_view_indices`, read
        without the rest of the row; 4 directions are the network views)."""
        node, front = self._node_front(x, y, theta)
        return self.embeddings[node, (front + network_view_indices(self.bins, directions)) % self.bins].astype(
            np.float32
        )

    def view_pose(self, x: float, y: float, theta: float) -> Pose:
        """Where a pose's observation is read from: its lattice node, facing its heading bin's direction."""
        node, front = self._node_front(x, y, theta)
        node_x, node_y = self.lattice.positions[node]
        return Pose(float(node_x), float(node_y), wrap_angle(2 * math.pi * front / self.bins))

    def request(self, x: float, y: float, theta: float) -> tuple[int, int]:
        """The (lattice node, heading bin) a pose's observation is read from."""
        return self._node_front(x, y, theta)

    @classmethod
    def load(
        cls, path: Path, lattice: Lattice, encoder_sha256: str, store_sha256: str, remedy: str = "ptm train embeddings"
    ) -> EmbeddingTable:
        """Read a cache written by `encode_house`, checking it belongs to this lattice, encoder and store (a stale
        one's error names `remedy`, the command that writes it anew)."""
        arrays = read_npz(path, ("embeddings", "encoder_sha256", "store_sha256"))
        for what, stored, current in (
            ("encoder", str(arrays["encoder_sha256"]), encoder_sha256),
            ("observation store", str(arrays["store_sha256"]), store_sha256),
        ):
            if stored != current:
                raise ArtifactError(
                    f"{path}: computed from {what} {stored[:12]}, the current one is {current[:12]} (run `{remedy}`)"
                )
        if arrays["embeddings"].shape[0] != len(lattice):
            raise ArtifactError(f"{path}: {arrays['embeddings'].shape[0]} nodes, the lattice has {len(lattice)}")
        return cls(lattice, arrays["embeddings"])


@dataclass
class EmbeddingObserver:
    """Observations as the frozen encoder sees them: each carries its embedding row (`EmbeddingTable.row`),
    the rows of the networks with an encoder of their own (`own`, by network), and its panorama too when a
    store is given (for saved maps and pictures)."""

    table: EmbeddingTable
    store: ObservationStore | None = None
    own: dict[str, EmbeddingTable] = field(default_factory=dict)

    def observe(self, pose: Pose) -> Observation:
        """The observation at `pose`."""
        panorama = self.store.observe(pose.x, pose.y, pose.theta) if self.store is not None else None
        own = {network: table.row(pose.x, pose.y, pose.theta) for network, table in self.own.items()}
        return Observation(panorama, pose, self.table.row(pose.x, pose.y, pose.theta), own)


def node_front_views(store: ObservationStore, cutter: ViewCutter, node: int, bins: int) -> np.ndarray:
    """(bins, S, S, 3) front views of one node at every cache direction (bins / views renders of 4 views)."""
    views = cutter.params.network_views
    out = np.empty((bins, cutter.params.view_size, cutter.params.view_size, 3), dtype=np.uint8)
    panorama = store.panorama(node)
    for step in range(bins // views):
        out[view_bins(step, bins, views)] = cutter.views(roll(panorama, 2 * math.pi * step / bins))
    return out


def to_tensor(views: np.ndarray) -> torch.Tensor:
    """(..., S, S, 3) uint8 views -> (..., 3, S, S) uint8 tensor."""
    return torch.from_numpy(np.ascontiguousarray(np.moveaxis(views, -1, -3)))


def encode_house(
    encoder: torch.nn.Module,
    store: ObservationStore,
    cutter: ViewCutter,
    bins: int,
    path: Path,
    encoder_sha256: str,
    batch_nodes: int = 16,
    progress=None,
) -> None:
    """Compute and write the cache of one house (atomically)."""
    nodes = store.index["nodes"]
    chunks = []
    encoder.eval()
    with torch.no_grad():
        for start in range(0, nodes, batch_nodes):
            stop = min(nodes, start + batch_nodes)
            views = np.stack([node_front_views(store, cutter, node, bins) for node in range(start, stop)])
            encoded = encoder(to_tensor(views).flatten(0, 1)).reshape(stop - start, bins, -1)
            chunks.append(encoded.numpy().astype(np.float16))
            if progress is not None:
                progress.update(stop - start)
    write_npz_atomic(
        path,
        {
            "embeddings": np.concatenate(chunks),
            "encoder_sha256": np.array(encoder_sha256),
            "store_sha256": np.array(store.content_digest()),
        },
        compress_level=1,
    )
