"""The observation store of one house: panoramas at heading 0 on a lattice, in a few compressed chunks.

Layout of `obs/<house>/`: `lattice.npz` (node positions), `chunk-NNNN.npz` (panoramas of nodes
[start, stop)), `progress.json` (chunks finished so far, with their sha256, while rendering) and
`index.json` (written last: the complete manifest). Any heading is served by rolling the stored
panorama (`ptm.sim.camera.roll`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ptm.data.lattice import Lattice
from ptm.io import ArtifactError, read_json, read_npz, sha256_file
from ptm.sim.camera import roll

INDEX = "index.json"
PROGRESS = "progress.json"
LATTICE = "lattice.npz"


def chunk_name(index: int) -> str:
    """File name of chunk `index`."""
    return f"chunk-{index:04d}.npz"


def chunk_ranges(nodes: int, chunk_size: int) -> list[tuple[int, int]]:
    """[start, stop) node ranges of the chunks."""
    return [(start, min(start + chunk_size, nodes)) for start in range(0, nodes, chunk_size)]


def valid_chunks(house_dir: Path, recorded: dict[str, str]) -> dict[str, str]:
    """The recorded chunks whose files exist with the recorded sha256."""
    return {
        name: digest
        for name, digest in recorded.items()
        if (house_dir / name).is_file() and sha256_file(house_dir / name) == digest
    }


@dataclass
class ObservationStore:
    """Read access to a finished store."""

    house_dir: Path
    index: dict[str, Any]
    lattice: Lattice
    _cache: dict[int, np.ndarray] = field(default_factory=dict, repr=False)

    @classmethod
    def open(cls, house_dir: str | Path) -> ObservationStore:
        """Open `obs/<house>`; the store must be complete (index.json present)."""
        house_dir = Path(house_dir)
        index = read_json(house_dir / INDEX, "observation store index (run `ptm render`)")
        positions = read_npz(house_dir / LATTICE, ("positions",))["positions"]
        if len(positions) != index["nodes"]:
            raise ArtifactError(f"{house_dir / LATTICE}: {len(positions)} nodes, index.json says {index['nodes']}")
        return cls(house_dir, index, Lattice(index["lattice_spacing_m"], positions))

    def _chunk(self, number: int) -> np.ndarray:
        if number not in self._cache:
            entry = self.index["chunks"][number]
            arrays = read_npz(self.house_dir / entry["file"], ("panoramas",))
            expected = entry["stop"] - entry["start"]
            if arrays["panoramas"].shape[0] != expected:
                raise ArtifactError(
                    f"{self.house_dir / entry['file']}: holds {arrays['panoramas'].shape[0]} "
                    f"panoramas, expected {expected}"
                )
            self._cache[number] = arrays["panoramas"]
        return self._cache[number]

    def panorama(self, node: int) -> np.ndarray:
        """The stored panorama of `node` (heading 0 = world +x at the centre column)."""
        if not 0 <= node < self.index["nodes"]:
            raise IndexError(f"node {node} outside 0..{self.index['nodes'] - 1}")
        size = self.index["chunk_size"]
        return self._chunk(node // size)[node % size]

    def observe(self, x: float, y: float, theta: float) -> np.ndarray:
        """The panorama at the lattice node nearest (x, y), rolled to heading `theta`."""
        node = int(self.lattice.nearest(x, y)[0])
        return roll(self.panorama(node), theta)

    def content_digest(self) -> str:
        """sha256 of the recorded chunks (names and digests): what a cache computed from this store depends on."""
        chunks = "".join(f"{entry['file']}\0{entry['sha256']}\n" for entry in self.index["chunks"])
        return hashlib.sha256(chunks.encode()).hexdigest()

    def verify(self) -> list[str]:
        """Names of chunk files that are missing or whose bytes changed since they were written."""
        recorded = {entry["file"]: entry["sha256"] for entry in self.index["chunks"]}
        good = valid_chunks(self.house_dir, recorded)
        return sorted(set(recorded) - set(good))
