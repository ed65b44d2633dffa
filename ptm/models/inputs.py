"""What the networks are fed, shared by their training (`ptm.learn`) and their inference wrappers
(`ptm.models.learned`): the hint as C's pose input, which cache directions are the network views, and the
candidates of R's narrowing rounds."""

from __future__ import annotations

import math

import numpy as np

from ptm.models.components import PoseHint

POSE_FEATURES = 3  # cos(bearing), sin(bearing), distance (m) of the hint; zeros for C without delta p


def hint_vector(hint: PoseHint | None) -> np.ndarray:
    """C's pose input for a hint (zeros without one)."""
    if hint is None:
        return np.zeros(POSE_FEATURES, np.float32)
    return np.array([math.cos(hint.bearing), math.sin(hint.bearing), hint.distance], np.float32)


def network_view_indices(bins: int, views: int) -> np.ndarray:
    """Indices of the network views in an embedding row: view i lies i quarter turns clockwise."""
    return (-np.arange(views) * (bins // views)) % bins


def round_spacing(round_index: int, bins: int) -> int:
    """Bins between the candidates of a narrowing round: a quarter turn, then a quarter of the last spacing."""
    return bins // 4 ** (round_index + 1)


def round_offsets(round_index: int, bins: int) -> np.ndarray:
    """Candidate rotations (bins) of one narrowing round, relative to the previous round's choice.

    Each candidate stands for the half-open interval [c - s/2, c + s/2) of its spacing s, and the four
    candidates of the next round tile the chosen interval exactly, so every rotation is reachable.
    """
    spacing = round_spacing(round_index, bins)
    if round_index == 0:
        return np.arange(4) * spacing
    return -2 * spacing + np.arange(4) * spacing + spacing // 2
