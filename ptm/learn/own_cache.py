"""The embedding caches of networks trained through an encoder of their own (SPTM's with
`networks.sptm.encoder: own`, L and R with `training.encoder: end_to_end`).

Such a network sees its views through its own encoder, so navigation cannot read them from the shared cache:
once trained, it caches the houses navigation reads (every split but the training houses) in
`<data>/models/<net>/embeddings/<house>.npz`, the shared cache's layout, recording its weights' sha256.
The learned components' observer hands each observation those rows beside the shared ones.
"""

from __future__ import annotations

from pathlib import Path

from tqdm import tqdm

from ptm.config import Params
from ptm.data.obs_store import ObservationStore
from ptm.io import ArtifactError, sha256_file
from ptm.learn.embeddings import encode_house
from ptm.learn.store import own_embedding_path, own_embedding_table, weights_path
from ptm.models.networks import ViewEncoder
from ptm.progress import quiet
from ptm.sim.camera import ViewCutter
from ptm.sim.house import all_houses, split_houses


def navigated_houses(data_dir: Path) -> list[str]:
    """The houses navigation, the sweeps and the probes read: every split but the training houses."""
    training = set(split_houses(data_dir, "train"))
    return [name for name in all_houses(data_dir) if name not in training]


def write_own_tables(params: Params, data_dir: Path, network: str, encoder: ViewEncoder) -> list[str]:
    """Cache the `navigated_houses`' views through `network`'s own encoder (`own_embedding_path`), recording the
    sha256 of the network's finished weights; returns the houses written (one cached by these weights already is
    kept)."""
    digest = sha256_file(weights_path(data_dir, network))
    cutter, bins = ViewCutter(params.camera), params.networks.heading_bins
    stores = {name: ObservationStore.open(Path(data_dir) / "obs" / name) for name in navigated_houses(data_dir)}
    bar = tqdm(
        total=sum(store.index["nodes"] for store in stores.values()),
        desc=f"embed {network}",
        unit="node",
        disable=quiet(),
    )
    written = []
    for name, store in stores.items():
        try:  # a house cached by these weights already (an interrupted run) is kept
            own_embedding_table(data_dir, network, name)
            bar.update(store.index["nodes"])
        except ArtifactError:
            encode_house(
                encoder, store, cutter, bins, own_embedding_path(data_dir, network, name), digest, progress=bar
            )
            written.append(name)
    bar.close()
    return written
