"""Bootstrap intervals over an evaluation's units, resampled within houses, and the paper's claims decided from them.

Units of one cell (method, setting) are resampled with replacement inside each house, so every
resample keeps each house's share of the episodes (a stratified bootstrap: with two test houses, a
bootstrap over houses would have two clusters to draw from). A unit that stands for a block of `n`
binary outcomes (Table 2's pairs of one sequence) is resampled as Binomial(n, its share). Intervals
are the 2.5 and 97.5 percentiles of `RESAMPLES` resamples, seeded.

Two methods run on the same units (every navigation method on one house's episodes, both controllers on
Table 5's pairs) are compared paired: a resample draws units and takes the difference of the two methods
on each, so the spread between easy and hard episodes, which both methods share, is not counted twice.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ptm.experiments.paper import Claim

RESAMPLES = 2000
LEVEL = 0.95
MIN_INDEPENDENT_UNITS = 3  # a claim's each side needs this many houses x exploration sequences
HOLDS, FAILS, UNMEASURED = "holds", "does not hold", "not measured"
CLAIM_RULE = (
    f"A claim holds when, at every setting it names (every one measured, if it names none), the "
    f"{LEVEL:.0%} bootstrap interval of the difference (paired where both methods ran the same episodes, "
    f"queries or pairs) lies wholly on the paper's side of 0; it does not "
    f"hold when the interval reaches 0 or beyond anywhere. It is not measured when its experiment did not "
    f"run, when a setting it names was not measured, or when either side rests on fewer than "
    f"{MIN_INDEPENDENT_UNITS} independent units (houses x exploration sequences; pairs or episodes drawn "
    f"from one sequence are not independent)."
)


def _cell(units: pd.DataFrame, method: str, setting: float) -> pd.DataFrame:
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


def _mean(cell: pd.DataFrame) -> float:
    """A cell's mean over its units, each weighted by its n."""
    return float((cell["value"] * cell["n"]).sum() / cell["n"].sum()) if len(cell) else float("nan")


def cell_intervals(units: pd.DataFrame, seed: int = 0) -> pd.DataFrame:
    """method, setting, mean, ci_low, ci_high, n for every cell of an evaluation's units."""
    rows = []
    for (method, setting), cell in units.groupby(["method", "setting"], sort=False):
        rng = np.random.default_rng([seed, zlib.crc32(str(method).encode()), int(round(float(setting) * 1000))])
        low, high = interval(resample_means(cell, rng))
        mean = _mean(cell)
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


def growth_samples(units: pd.DataFrame, method: str, rng: np.random.Generator) -> np.ndarray:
    """Bootstrap ratios of mean vertices at the longest length to those at (about) half of it, resampling
    exploration sequences within houses (both lengths from the same resample)."""
    rows = units[units["method"] == method]
    settings = np.sort(rows["setting"].astype(float).unique())
    if len(settings) < 2:
        return np.full(RESAMPLES, np.nan)
    last = settings[-1]
    half = settings[np.argmin(np.abs(settings - last / 2.0))]
    table = rows.pivot_table(index=["house", "unit"], columns="setting", values="value", aggfunc="first")
    ends, middles = np.zeros(RESAMPLES), np.zeros(RESAMPLES)
    for _, block in table.groupby(level="house"):
        picks = rng.integers(len(block), size=(RESAMPLES, len(block)))
        ends += block[last].to_numpy()[picks].sum(axis=1)
        middles += block[half].to_numpy()[picks].sum(axis=1)
    return ends / middles


@dataclass(frozen=True)
class Verdict:
    """A claim's outcome on one set of runs, with the evidence."""

    status: str
    detail: str


def _format_interval(low: float, high: float) -> str:
    return f"[{low:+.1f}, {high:+.1f}]"


def independent_units(units: pd.DataFrame) -> int:
    """Distinct (house, exploration sequence) among units: a unit's id starts with its sequence ("3/17": sequence 3)."""
    return len(set(zip(units["house"], units["unit"].astype(str).str.split("/").str[0])))


def decide(
    claim: Claim, units: pd.DataFrame | None, higher_is_better: bool, seed: int = 0, min_units: int = 0
) -> Verdict:
    """Decide one claim from an evaluation's units (None: the experiment did not run); a setting where either
    method's cell holds fewer than `min_units` units (the experiment's `min_units`) leaves it not measured."""
    if units is None:
        return Verdict(UNMEASURED, f"no {claim.experiment} run")
    if units.empty:
        return Verdict(
            UNMEASURED, f"the {claim.experiment} run has no units (e.g. no episode every method succeeded in)"
        )
    methods = set(units["method"])
    if not {claim.first, claim.second} <= methods:
        return Verdict(UNMEASURED, f"{claim.experiment} has no {claim.first!r} or {claim.second!r} rows")
    for method in (claim.first, claim.second):
        independent = independent_units(units[units["method"] == method])
        if independent < MIN_INDEPENDENT_UNITS:
            return Verdict(
                UNMEASURED,
                f"{method} rests on {independent} independent units (houses x sequences); "
                f"a claim needs at least {MIN_INDEPENDENT_UNITS}",
            )
    rng = np.random.default_rng(seed)
    if claim.kind == "slower_growth":
        first, second = growth_samples(units, claim.first, rng), growth_samples(units, claim.second, rng)
        low, high = interval(second - first)
        if np.isnan(low):
            return Verdict(UNMEASURED, "fewer than two exploration lengths")
        growth_high = interval(first)[1]
        bounded = claim.max_growth is None or growth_high < claim.max_growth
        status = HOLDS if low > 0 and bounded else FAILS
        bound = (
            ""
            if claim.max_growth is None
            else (
                f"; {claim.first}'s growth interval ends at x{growth_high:.2f} "
                f"(converging: below x{claim.max_growth:g})"
            )
        )
        return Verdict(
            status,
            f"growth from half to full length: {claim.first} x{np.nanmean(first):.2f}, "
            f"{claim.second} x{np.nanmean(second):.2f}; difference {_format_interval(low, high)}{bound}",
        )
    measured = sorted(
        set(units.loc[units["method"] == claim.first, "setting"].astype(float))
        & set(units.loc[units["method"] == claim.second, "setting"].astype(float))
    )
    missing = [] if claim.at is None else [s for s in claim.at if not any(np.isclose(s, measured))]
    if missing:
        return Verdict(UNMEASURED, f"setting {', '.join(f'{s:g}' for s in missing)} of {claim.at} was not measured")
    settings = measured if claim.at is None else list(claim.at)
    if not settings:
        return Verdict(UNMEASURED, "no setting measured for both methods")
    sign = 1.0 if higher_is_better else -1.0
    parts, shown, reversed_at = [], 0, []
    for setting in settings:
        first, second = _cell(units, claim.first, setting), _cell(units, claim.second, setting)
        fewest = min(int(first["n"].sum()), int(second["n"].sum()))
        if fewest < min_units:
            return Verdict(UNMEASURED, f"{fewest} units at {setting:g}; the experiment needs {min_units} a cell")
        low, high = interval(sign * resample_differences(first, second, rng))
        if np.isnan(low):
            return Verdict(UNMEASURED, f"no units at {setting:g}")
        shown += low > 0
        if high < 0:
            reversed_at.append(f"{setting:g}")
        parts.append(f"{setting:g}: {sign * (_mean(first) - _mean(second)):+.1f} {_format_interval(low, high)}")
    detail = f"{claim.first} over {claim.second}, advantage (95% CI) at " + "; ".join(parts)
    if shown == len(settings):
        return Verdict(HOLDS, detail)
    why = f"reversed at {', '.join(reversed_at)}" if reversed_at else "elsewhere the interval includes 0"
    return Verdict(FAILS, f"{detail} (shown at {shown} of {len(settings)} settings; {why})")
