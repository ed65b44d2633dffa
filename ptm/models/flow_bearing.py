"""The bearing of a target in sight from how the target's panorama is displaced against the agent's (ours).

A point at bearing phi and depth d from the agent, seen from the target's place (t metres away, towards
bearing beta), appears at phi + (t / d) sin(phi - beta) to first order: directions stream away from the
bearing travelled and close up behind it. So with both panoramas' embedding rows read in the agent's frame
(the target's turned by R's estimate), each agent direction b is matched against the target's directions
b - K .. b + K; its best match's offset k(b) is fitted, weighted by how clearly that match stands out, as
c + p sin(phi_b) + q cos(phi_b) = c + a sin(phi_b - beta), with a = t / d > 0. beta = atan2(-q, p); the
constant c takes up what R's turn left over. Nothing is trained, so nothing is fitted to four houses'
look or to exactly aligned pairs, as the locator is (why the fix takes its bearing from here:
docs/choices.md). Rows whose matches all tie give no direction: the fit then answers straight ahead.
"""

from __future__ import annotations

import math

import numpy as np


def direction_offsets(agent: np.ndarray, target: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """For each of the agent's directions (rows (bins, D), index 0 ahead, then counter-clockwise; the target's
    row turned to the agent's heading): the offset in bins (-window .. window) of the target's direction that
    matches it best by cosine, and how far that best match stands above the window's mean."""
    bins = len(agent)
    if target.shape != agent.shape:
        raise ValueError(f"flow bearing: rows of shape {agent.shape} and {target.shape}, expected the same")
    if not 0 < window < bins // 2:
        raise ValueError(f"flow bearing: a window of {window} bins, expected 1 to {bins // 2 - 1} for {bins} bins")
    a = agent / np.maximum(np.linalg.norm(agent, axis=1, keepdims=True), 1e-12)
    b = target / np.maximum(np.linalg.norm(target, axis=1, keepdims=True), 1e-12)
    offsets = np.arange(-window, window + 1)
    matches = np.einsum("nd,nkd->nk", a, b[(np.arange(bins)[:, None] + offsets[None, :]) % bins])
    return offsets[matches.argmax(1)].astype(np.float64), matches.max(1) - matches.mean(1)


def flow_bearing(agent: np.ndarray, target: np.ndarray, window: int) -> float:
    """The target's bearing in the agent's frame (radians, counter-clockwise from ahead) from the two rows'
    direction offsets (see the module's docstring)."""
    offsets, weights = direction_offsets(agent, target, window)
    phi = 2 * math.pi * np.arange(len(agent)) / len(agent)
    design = np.stack([np.ones_like(phi), np.sin(phi), np.cos(phi)], axis=1)
    _, p, q = np.linalg.lstsq(design * weights[:, None], offsets * weights, rcond=None)[0]
    return math.atan2(-q, p)
