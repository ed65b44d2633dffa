"""Procedural, seamlessly tiling textures; train and test draw from disjoint banks.

Distinct textures are what make places recognisable (SPTM kept separate train and test texture sets;
so do we). A bank is a list of RGB tiles made from one seed stream per split, so the two banks share no
tile by construction; `bank_digests` lets a test check that.
"""

from __future__ import annotations

import colorsys
import hashlib

import numpy as np

TILE = 128
FAMILIES = ("checker", "stripes", "bricks", "tiles", "planks", "blobs", "dots", "waves")


def _palette(rng: np.random.Generator, count: int) -> np.ndarray:
    hue = rng.random()
    colours = []
    for index in range(count):
        shifted = (hue + index * rng.uniform(0.08, 0.5)) % 1.0
        saturation = rng.uniform(0.25, 0.9)
        value = rng.uniform(0.35, 0.95) if index % 2 == 0 else rng.uniform(0.15, 0.6)
        colours.append(colorsys.hsv_to_rgb(shifted, saturation, value))
    return (np.array(colours) * 255.0).astype(np.float32)


def _periodic_noise(rng: np.random.Generator, cells: int) -> np.ndarray:
    """Smooth noise in [0, 1] that tiles: a random periodic grid upsampled by Fourier interpolation."""
    coarse = rng.random((cells, cells))
    spectrum = np.fft.fft2(coarse)
    padded = np.zeros((TILE, TILE), dtype=complex)
    half = cells // 2
    padded[:half, :half] = spectrum[:half, :half]
    padded[:half, -half:] = spectrum[:half, -half:]
    padded[-half:, :half] = spectrum[-half:, :half]
    padded[-half:, -half:] = spectrum[-half:, -half:]
    field = np.real(np.fft.ifft2(padded))
    return (field - field.min()) / max(np.ptp(field), 1e-9)


def _pattern(family: str, rng: np.random.Generator) -> np.ndarray:
    """A [0, 1] mask of shape (TILE, TILE) or an integer label map, periodic over the tile."""
    y, x = np.mgrid[0:TILE, 0:TILE].astype(np.float32)
    repeats = int(rng.choice([2, 4, 8]))
    period = TILE / repeats
    if family == "checker":
        return ((x // period + y // period) % 2).astype(np.float32)
    if family == "stripes":
        width = rng.uniform(0.2, 0.6)
        return ((((x + y) if rng.random() < 0.5 else x) % period) < width * period).astype(np.float32)
    if family == "bricks":
        rows = y // (period / 2)
        offset = (rows % 2) * period / 2
        mortar = ((y % (period / 2)) < 2) | (((x + offset) % period) < 2)
        return mortar.astype(np.float32)
    if family == "tiles":
        grout = ((x % period) < 3) | ((y % period) < 3)
        return grout.astype(np.float32) + 0.5 * ((x // period + y // period) % 2)
    if family == "planks":
        seams = (y % period) < 2
        grain = 0.35 * np.sin(2 * np.pi * (x / TILE * repeats * 2 + 3 * _periodic_noise(rng, 8)))
        return np.clip(seams + 0.5 + grain, 0.0, 1.0)
    if family == "blobs":
        return _periodic_noise(rng, int(rng.choice([4, 8, 16])))
    if family == "dots":
        cx, cy = (x % period) - period / 2, (y % period) - period / 2
        return (np.hypot(cx, cy) < period * rng.uniform(0.15, 0.4)).astype(np.float32)
    waves = np.sin(2 * np.pi * x / TILE * repeats + 2 * np.sin(2 * np.pi * y / TILE * int(rng.choice([1, 2]))))
    return (waves + 1.0) / 2.0


def make_texture(seed_sequence: np.random.SeedSequence) -> np.ndarray:
    """One RGB uint8 tile (TILE x TILE x 3) from a seed sequence."""
    rng = np.random.default_rng(seed_sequence)
    family = FAMILIES[int(rng.integers(len(FAMILIES)))]
    mask = _pattern(family, rng)
    low, high, accent = _palette(rng, 3)
    image = low[None, None, :] * (1.0 - mask[..., None]) + high[None, None, :] * mask[..., None]
    speckle = _periodic_noise(rng, 32)[..., None]
    image = image * (0.85 + 0.3 * speckle) + accent[None, None, :] * 0.1 * (speckle > 0.8)
    return np.clip(image, 0, 255).astype(np.uint8)


def texture_bank(seed: int, split: str, count: int) -> list[np.ndarray]:
    """The `count` tiles of a split's bank; banks of different splits never share a seed stream."""
    split_key = {"train": 0, "test": 1, "val": 2}[split]
    root = np.random.SeedSequence(seed, spawn_key=(7, split_key))
    return [make_texture(child) for child in root.spawn(count)]


def bank_digests(bank: list[np.ndarray]) -> set[str]:
    """sha256 of each tile's pixels, to check two banks are disjoint."""
    return {hashlib.sha256(tile.tobytes()).hexdigest() for tile in bank}
