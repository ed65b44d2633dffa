"""How far could aligning views take R? Two estimates with nothing trained, beside R, on R's own pairs.

R narrows a rotation in three 4-way rounds over the frozen encoder's view embeddings. `ptm diagnose
r-alignment` scores, on the pairs R's quality is measured on (`rotation_quality`'s), two exhaustive
searches: the roll of the cached embedding rows (every heading bin) with the largest summed cosine, and the
column roll of the panoramas' pixels with the largest correlation. Where R follows the embeddings' roll,
R's heads are not what limits it; where the pixels' roll grows alike with the distance between the two
panoramas, parallax does: near walls and furniture shift by different angles from two places.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ptm.config import Params
from ptm.data.obs_store import ObservationStore
from ptm.data.observations import Observation
from ptm.data.truth import load_truths
from ptm.errors import InputError
from ptm.learn.held_out import estimate_quality, rotation_quality
from ptm.learn.modules import RotationModule
from ptm.learn.store import embedding_tables, load_weights, weights_path
from ptm.models.learned import unit_rows
from ptm.sim.house import split_houses

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def aligned_rotation(a: Observation, b: Observation) -> float:
    """The counter-clockwise rotation from a's heading to b's: the roll k (in bins) of b's row that best
    matches a's, since b's direction j shows what a's direction j + k does when b is turned k bins."""
    row_a, row_b = (unit_rows(np.asarray(observation.embedding, dtype=np.float32)) for observation in (a, b))
    bins = len(row_a)
    scores = [float((np.roll(row_a, -shift, axis=0) * row_b).sum()) for shift in range(bins)]
    return 2 * math.pi * int(np.argmax(scores)) / bins


def pixel_aligned_rotation(a: Observation, b: Observation) -> float:
    """The counter-clockwise rotation from a's heading to b's: the whole-column roll of a's panorama (its pixels,
    standardized) that correlates best with b's, at the panorama's resolution (360 / width degrees)."""
    first, second = (_standardized(observation.panorama) for observation in (a, b))
    width = first.shape[1]
    scores = [float((np.roll(first, shift, axis=1) * second).sum()) for shift in range(width)]
    return 2 * math.pi * int(np.argmax(scores)) / width


def _standardized(panorama: np.ndarray | None) -> np.ndarray:
    if panorama is None:
        raise InputError("pixel alignment needs the observations' panoramas (observation stores)")
    pixels = panorama.astype(np.float32)
    return (pixels - pixels.mean()) / max(float(pixels.std()), 1e-6)


def _summary(quality: dict[str, Any]) -> dict[str, Any]:
    return {
        "median_error_deg": quality["median_error_deg"],
        "within_10_deg": quality["within_10_deg"],
        "by_distance": {band: entry["median_error_deg"] for band, entry in quality["by_distance"].items()},
    }


SPLITS = ("train", "test", "val")  # the generated splits, in the order they are reported


def alignment_diagnosis(
    params: Params, data_dir: Path, splits: tuple[str, ...] = SPLITS[:2], count: int = 400
) -> dict[str, Any]:
    """Per split: R's error and both aligned rolls' on the same pairs, overall and by distance band."""
    module = load_weights(weights_path(data_dir, "r"), "r", RotationModule)
    out: dict[str, Any] = {"pairs_per_split": count, "heading_bins": params.networks.heading_bins}
    for split in splits:
        houses = split_houses(data_dir, split)
        tables = embedding_tables(params, data_dir, houses)
        truths, ordered = load_truths(params, data_dir, houses), [tables[name] for name in houses]
        stores = [ObservationStore.open(Path(data_dir) / "obs" / name) for name in houses]
        out[split] = {
            "r": _summary(rotation_quality(module, truths, ordered, params, count)),
            "aligned_embeddings": _summary(estimate_quality(aligned_rotation, truths, ordered, params, count)),
            "aligned_pixels": _summary(
                estimate_quality(pixel_aligned_rotation, truths, ordered, params, count, stores)
            ),
        }
    return out


ESTIMATES = {"r": "R (learned)", "aligned_embeddings": "embeddings' best roll", "aligned_pixels": "pixels' best roll"}


def alignment_figure(diagnosis: dict[str, Any]) -> Figure:
    """Median error by distance band of R and both aligned rolls, one panel per split, the 3-degree target drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    splits = [split for split in SPLITS if split in diagnosis]
    figure, panels = plt.subplots(1, len(splits), figsize=(5 * len(splits), 3.8), dpi=110, sharey=True, squeeze=False)
    width = 0.8 / len(ESTIMATES)
    for axes, split in zip(panels[0], splits):
        bands = list(diagnosis[split]["r"]["by_distance"])
        for number, (key, label) in enumerate(ESTIMATES.items()):
            medians = [diagnosis[split][key]["by_distance"][band] or 0.0 for band in bands]
            axes.bar(
                np.arange(len(bands)) + (number - 1) * width,
                medians,
                width,
                label=f"{label}: {diagnosis[split][key]['median_error_deg']:.1f} overall",
            )
        axes.axhline(3.0, color="black", linestyle="--", linewidth=0.8, label="3 degrees")
        axes.set_xticks(np.arange(len(bands)), bands)
        axes.set_xlabel("distance between the two panoramas")
        axes.set_title(f"{split} houses ({diagnosis['pairs_per_split']} pairs)")
        axes.legend(fontsize=7)
    panels[0][0].set_ylabel("median absolute error (degrees)")
    figure.tight_layout()
    return figure
