"""Where trained networks and embedding caches live, and loading them safely.

`<data>/models/<net>/` holds Lightning's checkpoints (`last.ckpt`, for resuming) and `weights.pt`, the
finished network: {"network", "hparams", "state_dict"} written atomically and read back with
`torch.load(weights_only=True)`. `<data>/embeddings/<house>.npz` are the encoder's caches.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import torch

from ptm.config import Params
from ptm.io import ArtifactError, sha256_file, write_bytes_atomic
from ptm.models.platt import CALIBRATION_FILE, ScoreCalibration, read_calibration
from ptm.models.trained import read_checkpoint

if TYPE_CHECKING:
    from ptm.learn.embeddings import EmbeddingTable

WEIGHTS = "weights.pt"
CONTROLLER_CURVE_FILE = "c_reach_curve.json"

Module = TypeVar("Module", bound=torch.nn.Module)


def model_dir(data_dir: Path, network: str) -> Path:
    """`<data>/models/<network>`."""
    return Path(data_dir) / "models" / network


def weights_path(data_dir: Path, network: str) -> Path:
    """The finished network's file."""
    return model_dir(data_dir, network) / WEIGHTS


def calibration_path(data_dir: Path) -> Path:
    """Where `ptm train l` writes L's Platt scaling."""
    return model_dir(data_dir, "l") / CALIBRATION_FILE


def l_calibration(params: Params, data_dir: Path) -> ScoreCalibration:
    """L's Platt scaling as `ptm train l` fitted it, or L's own sigmoid with `training.l.calibration_pairs: 0`."""
    if not params.training.l.calibration_pairs:
        return ScoreCalibration()
    return read_calibration(calibration_path(data_dir))


def controller_curve_path(data_dir: Path) -> Path:
    """Where `ptm train l` writes the oracle L's curve fitted to the trained C's own rollouts (L's labels)."""
    return model_dir(data_dir, "l") / CONTROLLER_CURVE_FILE


def save_weights(module: torch.nn.Module, network: str, hparams: dict[str, Any], path: Path) -> None:
    """Write a finished network atomically."""
    buffer = io.BytesIO()
    torch.save({"network": network, "hparams": dict(hparams), "state_dict": module.state_dict()}, buffer)
    write_bytes_atomic(path, buffer.getvalue())


def load_weights(path: Path, network: str, cls: type[Module]) -> Module:
    """The network in `path`, rebuilt from its hyperparameters (`cls.from_hparams`, or `cls(**hparams)` for a class
    without it; `ptm.models.trained.load_head` loads a head alone); a one-line error for a missing, broken or
    wrong file."""
    stored = read_checkpoint(path, network)
    build = getattr(cls, "from_hparams", None)
    module = build(stored["hparams"]) if build is not None else cls(**stored["hparams"])
    try:
        module.load_state_dict(stored["state_dict"])
    except RuntimeError as exc:
        raise ArtifactError(f"{path}: weights do not fit {cls.__name__} ({str(exc)[:160]})") from None
    return module.eval()


def encoder_digest(data_dir: Path) -> str:
    """sha256 of the encoder's weights file (embedding caches record it)."""
    path = weights_path(data_dir, "encoder")
    if not path.is_file():
        raise ArtifactError(f"{path}: no such checkpoint (run `ptm train encoder`)")
    return sha256_file(path)


def embedding_path(data_dir: Path, house: str) -> Path:
    """`<data>/embeddings/<house>.npz`."""
    return Path(data_dir) / "embeddings" / f"{house}.npz"


def own_embedding_path(data_dir: Path, network: str, house: str) -> Path:
    """`<data>/models/<network>/embeddings/<house>.npz`: the cache of a network trained with its own encoder."""
    return model_dir(data_dir, network) / "embeddings" / f"{house}.npz"


def embedding_tables(params: Params, data_dir: Path, houses: list[str]) -> dict:
    """The embedding caches of `houses`, checked against the encoder checkpoint and the observation stores."""
    from ptm.data.obs_store import ObservationStore
    from ptm.learn.embeddings import EmbeddingTable

    digest = encoder_digest(data_dir)
    tables = {}
    for house in houses:
        store = ObservationStore.open(Path(data_dir) / "obs" / house)
        tables[house] = EmbeddingTable.load(
            embedding_path(data_dir, house), store.lattice, digest, store.content_digest()
        )
    return tables


def own_embedding_table(data_dir: Path, network: str, house: str) -> EmbeddingTable:
    """The `EmbeddingTable` of one house through `network`'s own encoder, checked against that network's weights
    and the house's observation store."""
    from ptm.data.obs_store import ObservationStore
    from ptm.learn.embeddings import EmbeddingTable

    store = ObservationStore.open(Path(data_dir) / "obs" / house)
    path = own_embedding_path(data_dir, network, house)
    if not path.is_file():
        raise ArtifactError(f"{path}: no such cache ({network} has its own encoder; run `ptm train {network}`)")
    return EmbeddingTable.load(
        path,
        store.lattice,
        sha256_file(weights_path(data_dir, network)),
        store.content_digest(),
        f"ptm train {network}",
    )
