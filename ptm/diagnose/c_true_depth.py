"""How far would C get if its views showed free space exactly? `ptm diagnose c-true-depth`.

C sees free space only as well as the frozen encoder shows it: `ptm diagnose c-teacher` measures how much
of the ray-cast free distances a linear reader recovers from the embeddings. This diagnostic takes that
loss away. In a scratch folder (`<data>/diagnostics/c-true-depth`) every cached direction embedding of
the training, validation and test houses is followed by its view's ray-cast log free distances (the
encoder's depth labels, `networks.encoder_depth_*`); C is trained there as `ptm train c` trains it (the same seeding), with
its free-distance reader on (`networks.c_depth_weight`, 1 where it is off), which then learns to pass the
exact distances to C's trunk; and the three C probes of `ptm diagnose c-vision` run on the test houses'
pairs. The houses, explorations and the encoder's checkpoint are linked from the data folder. The
scratch C and its runs go to an MLflow store of its own in the scratch folder, so the pipeline's C, its
runs and its model registry are untouched. Each call trains C again; an interrupted one resumes its fits.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ptm.config import Params
from ptm.data.truth import load_truths
from ptm.diagnose.c_vision import vision_diagnosis
from ptm.errors import InputError
from ptm.experiments.control_probes import C_PROBES
from ptm.io import read_npz, write_npz_atomic
from ptm.learn.samples import view_depth_table
from ptm.learn.store import embedding_path, model_dir
from ptm.learn.train import train
from ptm.sim.house import split_houses
from ptm.tracking.runs import tracking_at

SPLITS = ("train", "val", "test")  # C trains, is validated and is probed on these
LINKED = ("envs", "obs", "truth", "explore")  # what C's training and probes read besides the embeddings


def scratch_folder(data_dir: Path) -> Path:
    """`<data>/diagnostics/c-true-depth`."""
    return Path(data_dir) / "diagnostics" / "c-true-depth"


def true_depth_params(params: Params) -> Params:
    """The params C trains under in the scratch folder: direction rows wider by the depth bins, the reader on."""
    networks = params.networks
    return params.model_copy(
        update={
            "networks": networks.model_copy(
                update={
                    "embedding": networks.embedding + networks.encoder_depth_bins,
                    "c_depth_weight": networks.c_depth_weight or 1.0,
                }
            )
        }
    )


def write_true_depth_tables(params: Params, data_dir: Path, scratch: Path, houses: list[str]) -> None:
    """Each house's embedding cache with every (node, heading bin) row followed by its view's ray-cast log free
    distances, written to the scratch folder with the source's digests (so that the same checks hold)."""
    networks = params.networks
    for house, truth in zip(houses, load_truths(params, data_dir, houses)):
        source = embedding_path(data_dir, house)
        arrays = read_npz(source, ("embeddings", "encoder_sha256", "store_sha256"))
        table = arrays["embeddings"]
        if table.shape[2] != networks.embedding:
            raise InputError(
                f"{source}: embeddings of width {table.shape[2]}, networks.embedding is {networks.embedding}"
            )
        depths = view_depth_table(
            truth, table.shape[1], params.camera.view_fov_deg, networks.encoder_depth_bins, networks.encoder_depth_max_m
        )
        write_npz_atomic(
            embedding_path(scratch, house),
            {**arrays, "embeddings": np.concatenate([table, depths.astype(table.dtype)], axis=2)},
            params.render.compress_level,
        )


def link_inputs(data_dir: Path, scratch: Path) -> None:
    """Link the data folder's houses, explorations and encoder checkpoint into the scratch folder."""
    targets = {name: Path(data_dir) / name for name in LINKED} | {"models/encoder": model_dir(data_dir, "encoder")}
    for name, target in targets.items():
        link = scratch / name
        link.parent.mkdir(parents=True, exist_ok=True)
        if link.exists() and not link.is_symlink():
            raise InputError(
                f"{link}: a folder or file of its own, expected the link to {target} this diagnostic makes"
            )
        link.unlink(missing_ok=True)
        link.symlink_to(target.resolve(), target_is_directory=True)


def true_depth_diagnosis(
    params: Params, data_dir: Path, workers: int = 1, scratch: Path | None = None
) -> dict[str, Any]:
    """C trained and probed on views that carry their exact free distances (see the module's docstring)."""
    scratch = Path(scratch) if scratch is not None else scratch_folder(data_dir)
    houses = [house for split in SPLITS for house in split_houses(Path(data_dir), split)]
    scratch.mkdir(parents=True, exist_ok=True)
    link_inputs(data_dir, scratch)
    write_true_depth_tables(params, data_dir, scratch, houses)
    widened = true_depth_params(params)
    with tracking_at(f"sqlite:///{(scratch / 'mlflow.db').resolve()}"):
        summary = train(widened, scratch, "c")
    result = vision_diagnosis(widened, scratch, C_PROBES, workers=workers)
    networks = widened.networks
    return {
        "folder": str(scratch),
        "free_distances": {"bins": networks.encoder_depth_bins, "max_m": networks.encoder_depth_max_m},
        "c_depth_weight": networks.c_depth_weight,
        "raw_views": networks.c_raw_views,
        "imitation_val_accuracy": summary.get("imitation", {}).get("val_accuracy"),
        **result,
    }
