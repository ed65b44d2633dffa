"""Bootstrap intervals over an evaluation's units, resampled within houses: the project's one interval.

Units of one cell (method, setting) are resampled with replacement inside each house, so every
resample keeps each house's share of the episodes (a stratified bootstrap: with two test houses, a
bootstrap over houses would have two clusters to draw from). A unit that stands for a block of `n`
binary outcomes (Table 2's pairs of one sequence) is resampled as Binomial(n, its share). Intervals
are the 2.5 and 97.5 percentiles of `RESAMPLES` resamples, seeded. The report's tables and claims and the
probes' JSON (`ptm diagnose`) all take their intervals from here.

Two methods run on the same units (every navigation method on one house's episodes, both controllers on
Table 5's pairs) are compared paired: a resample draws units and takes the difference of the two methods
on each, so the spread between easy and hard episodes, which both methods share, is not counted twice.
"""

from __future__ import annotations

import zlib

import numpy as np
import pandas as pd

RESAMPLES = 2000
LEVEL = 0.95


def cell_of(units: pd.DataFrame, method: str, setting: float) -> pd.DataFrame:
    return units[(units["method"] == method) & np.isclose(units["setting"].astype(float), float(setting))]


def resample_means(cell: pd.DataFrame, rng: np.random.Generator, resamples: int = RESAMPLES) -> np.ndarray:
    """`resamples` bootstrap means of one cell's units (weighted by n), stratified by house."""
    totals, weights = np.zeros(resamples), 0.0
    for _, rows in cell.groupby("house", sort=True):
        values, counts = rows["value"].to_numpy(float), rows["n"].to_numpy(int)
        if (counts > 1).any():
            successes = rng.binomial(counts, np.clip(values / 100.0, 0.0, 1.0), size=(resamples, len(rows)))
            totals += 100.0 * successes.sum(axis=1)
            weights += counts.sum()
        else:
            picks = rng.integers(len(rows), size=(resamples, len(rows)))
            totals += values[picks].sum(axis=1)
            weights += len(rows)
    return totals / weights if weights else np.full(resamples, np.nan)


def resample_differences(
    first: pd.DataFrame, second: pd.DataFrame, rng: np.random.Generator, resamples: int = RESAMPLES
) -> np.ndarray:
    """Bootstrap means of `first` - `second` (two cells): paired where both hold the same single-outcome units,
    else each cell resampled on its own."""
    keys = ["house", "unit"]
    same_units = (
        len(first) == len(second)
        and (first["n"] == 1).all()
        and (second["n"] == 1).all()
        and not first.duplicated(keys).any()
        and set(zip(first["house"], first["unit"])) == set(zip(second["house"], second["unit"]))
    )
    if not same_units:
        return resample_means(first, rng, resamples) - resample_means(second, rng, resamples)
    both = first.merge(second, on=keys, suffixes=("_first", "_second"))
    both = both.assign(value=both["value_first"] - both["value_second"], n=1)
    return resample_means(both.sort_values(keys), rng, resamples)


def interval(samples: np.ndarray) -> tuple[float, float]:
    """The central LEVEL percentile interval."""
    if np.isnan(samples).all():
        return float("nan"), float("nan")
    tail = 100.0 * (1.0 - LEVEL) / 2.0
    low, high = np.nanpercentile(samples, [tail, 100.0 - tail])
    return float(low), float(high)


def cell_mean(cell: pd.DataFrame) -> float:
    """A cell's mean over its units, each weighted by its n."""
    return float((cell["value"] * cell["n"]).sum() / cell["n"].sum()) if len(cell) else float("nan")


def cell_intervals(units: pd.DataFrame, seed: int = 0) -> pd.DataFrame:
    """method, setting, mean, ci_low, ci_high, n for every cell of an evaluation's units."""
    rows = []
    for (method, setting), cell in units.groupby(["method", "setting"], sort=False):
        rng = np.random.default_rng([seed, zlib.crc32(str(method).encode()), int(round(float(setting) * 1000))])
        low, high = interval(resample_means(cell, rng))
        mean = cell_mean(cell)
        rows.append(
            {
                "method": method,
                "setting": float(setting),
                "mean": mean,
                "ci_low": low,
                "ci_high": high,
                "n": int(cell["n"].sum()),
            }
        )
    return pd.DataFrame(rows, columns=["method", "setting", "mean", "ci_low", "ci_high", "n"])
