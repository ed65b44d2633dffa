"""Navigation episodes on one map, kept for every later experiment that runs the same ones.

A group of episodes (one house, exploration sequence, method and length: the map, the navigator and the
house's episodes, in order, on a world seeded by the sequence) gives the same rows in every experiment that
runs it, when every component is learned: Table 3's SPTM rows are Table 1's, and so are the ablation's
learned rows and the swept tables' fixed rows at the longest length. A group's rows and its map's measures
are kept in `<data>/cache/episodes/`, each file named by a digest of all they depend on: the package's
source, the params, the method as the experiment resolved it, the house, sequence and length, and the
contents of the data the maps, networks and worlds read. Oracles draw their noise in the order they are
asked, so a method that hands any network to its oracle is never kept; `parallel.reuse: false` keeps
nothing either.
"""

from __future__ import annotations

import hashlib
import json
import logging
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ptm.config import Params
from ptm.experiments.pair_cache import CACHE_ROOT, source_digest
from ptm.experiments.spec import MethodSpec
from ptm.io import ArtifactError, read_json, write_bytes_atomic

CACHE_DIR = Path(CACHE_ROOT) / "episodes"
DATA_FOLDERS = ("envs", "truth", "explore", "embeddings", "models", "calibration")  # what navigation reads
LOG = logging.getLogger(__name__)


def data_digest(data_dir: str) -> str:
    """sha256 of the contents of every file navigation reads under `data_dir` (training checkpoints aside),
    read again whenever one of them is written, removed or added (a process may outlive a retraining)."""
    root = Path(data_dir)
    files = [
        path
        for folder in DATA_FOLDERS
        for path in sorted((root / folder).rglob("*"))
        if path.is_file() and "checkpoints" not in path.relative_to(root).parts
    ]
    stamps = tuple((path.relative_to(root).as_posix(), path.stat().st_size, path.stat().st_mtime_ns) for path in files)
    return _contents_digest(data_dir, stamps)


@lru_cache(maxsize=4)
def _contents_digest(data_dir: str, stamps: tuple[tuple[str, int, int], ...]) -> str:
    digest = hashlib.sha256()
    for name, _, _ in stamps:
        digest.update(name.encode())
        digest.update(hashlib.sha256((Path(data_dir) / name).read_bytes()).digest())
    return digest.hexdigest()


def group_key(params: Params, data_dir: Path, house: str, sequence: int, method: MethodSpec, length: int) -> str | None:
    """The digest that names one group's kept rows, or None when they are not kept (oracle components, or
    `parallel.reuse` off)."""
    if params.components != "learned" or method.oracles or not params.parallel.reuse:
        return None
    payload = {
        "source": source_digest(),
        "params": params.model_dump(mode="json"),
        "data": data_digest(str(Path(data_dir).resolve())),
        "method": method.model_dump(mode="json", exclude={"id", "label"}),
        "house": house,
        "sequence": sequence,
        "length": length,
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def group_path(data_dir: Path, key: str) -> Path:
    """Where the group named `key` is kept."""
    return Path(data_dir) / CACHE_DIR / f"{key}.json"


def read_group(data_dir: Path, key: str) -> dict[str, Any] | None:
    """The kept group (`rows`, `measures`), or None when none is kept or its file is damaged (then it runs again)."""
    path = group_path(data_dir, key)
    if not path.is_file():
        return None
    try:
        group = read_json(path, "kept navigation episodes")
    except ArtifactError as exc:
        LOG.warning("%s; its episodes run again", exc)
        return None
    if not isinstance(group, dict) or not isinstance(group.get("rows"), list) or "measures" not in group:
        LOG.warning("%s: expected rows and measures; its episodes run again", path)
        return None
    return group


def _plain(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not kept in JSON")


def keep_group(data_dir: Path, key: str, rows: list[dict[str, Any]], measures: dict[str, Any]) -> None:
    """Keep a group's episode rows and its map's measures (atomically)."""
    path = group_path(data_dir, key)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps({"rows": rows, "measures": measures}, sort_keys=True, default=_plain)
    write_bytes_atomic(path, text.encode())
