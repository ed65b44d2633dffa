"""L and R between the steps of an exploration sequence, kept on disk for every later build over them.

PTM's builders read and fill one pair of matrices per step list (`HouseContext.pair_tables`). With learned
L and R, whose answers depend on their weights and the observations alone, those matrices are the same in
every experiment of a pipeline run: Tables 1 to 4, Figures 4 and 5, the ablation and the sweeps all build
maps over the same sequences. So they are kept in `<data>/cache/pairs/`, each file named by a digest of what
fixes its entries: the two networks' `fingerprint`s, the steps' embedding rows and the package's source. A
build then asks L and R only for the pairs that no earlier build, of any stage, asked. Oracle components draw
their noise in the order pairs are asked, so their matrices are never kept; `parallel.reuse: false` keeps
none at all.
"""

from __future__ import annotations

import hashlib
import logging
from functools import lru_cache
from pathlib import Path

import numpy as np

from ptm.data.observations import Step
from ptm.io import ArtifactError, read_npz, write_npz_atomic
from ptm.models.components import Reachability, Rotation

CACHE_ROOT = "cache"  # in the data folder: what `dvc repro` would rebuild, never a stage's output
CACHE_DIR = Path(CACHE_ROOT) / "pairs"
ARRAYS = ("size", "score_index", "score_values", "turn_index", "turn_values")
LOG = logging.getLogger(__name__)


@lru_cache(maxsize=1)
def source_digest() -> str:
    """sha256 of every module of the package: kept matrices never outlive the code that computed them."""
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def tables_key(reach: Reachability, rotation: Rotation, steps: list[Step]) -> str | None:
    """The digest that names the matrices of L and R over `steps`, or None when either is not a learned
    network (an oracle's draws depend on the order pairs are asked in)."""
    from ptm.models.learned import LearnedReachability, LearnedRotation  # torch, which `ptm bench --help` spares

    if not isinstance(reach, LearnedReachability) or not isinstance(rotation, LearnedRotation):
        return None
    digest = hashlib.sha256(f"{source_digest()}|{reach.fingerprint}|{rotation.fingerprint}|{len(steps)}".encode())
    for step in steps:
        observation = step.observation
        if observation.embedding is None:
            return None
        digest.update(observation.embedding.tobytes())
        for name in sorted(observation.own_embeddings):
            digest.update(name.encode())
            digest.update(observation.own_embeddings[name].tobytes())
    return digest.hexdigest()


def cache_path(data_dir: Path, key: str) -> Path:
    """Where the matrices named `key` are kept."""
    return Path(data_dir) / CACHE_DIR / f"{key}.npz"


def known_entries(matrix: np.ndarray) -> int:
    """How many entries of a matrix have been asked (are not NaN)."""
    return int(np.count_nonzero(~np.isnan(matrix)))


def fill_from(path: Path, scores: np.ndarray, turns: np.ndarray) -> None:
    """Fill the NaN entries of `scores` and `turns` with those kept at `path` (nothing when it is missing or
    damaged: the entries are then asked again, and the file is rewritten)."""
    if not path.is_file():
        return
    try:
        kept = read_npz(path, ARRAYS)
    except ArtifactError as exc:
        LOG.warning("%s; its pairs are asked again", exc)
        return
    if int(kept["size"]) != len(scores):
        LOG.warning("%s: kept for %d steps, not %d; its pairs are asked again", path, int(kept["size"]), len(scores))
        return
    for matrix, index, values in ((scores, "score_index", "score_values"), (turns, "turn_index", "turn_values")):
        flat = matrix.reshape(-1)
        where = kept[index]
        missing = np.isnan(flat[where])
        flat[where[missing]] = kept[values][missing]


def keep(path: Path, scores: np.ndarray, turns: np.ndarray) -> None:
    """Write the asked entries of both matrices to `path` atomically, with any that another process kept there
    since they were read (those fill this process's NaNs first)."""
    fill_from(path, scores, turns)
    arrays: dict[str, np.ndarray] = {"size": np.array(len(scores))}
    for matrix, index, values in ((scores, "score_index", "score_values"), (turns, "turn_index", "turn_values")):
        flat = matrix.reshape(-1)
        where = np.flatnonzero(~np.isnan(flat))
        arrays[index], arrays[values] = where, flat[where]
    path.parent.mkdir(parents=True, exist_ok=True)
    write_npz_atomic(path, arrays, compress_level=1)
