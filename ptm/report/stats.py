"""The paper's claims decided from bootstrap intervals over an evaluation's units (`ptm.experiments.intervals`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ptm.experiments.intervals import LEVEL, RESAMPLES, cell_mean, cell_of, interval, resample_differences
from ptm.experiments.paper import Claim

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
        return _decide_growth(claim, units, rng)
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
        first, second = cell_of(units, claim.first, setting), cell_of(units, claim.second, setting)
        fewest = min(int(first["n"].sum()), int(second["n"].sum()))
        if fewest < min_units:
            return Verdict(UNMEASURED, f"{fewest} units at {setting:g}; the experiment needs {min_units} a cell")
        low, high = interval(sign * resample_differences(first, second, rng))
        if np.isnan(low):
            return Verdict(UNMEASURED, f"no units at {setting:g}")
        shown += low > 0
        if high < 0:
            reversed_at.append(f"{setting:g}")
        parts.append(f"{setting:g}: {sign * (cell_mean(first) - cell_mean(second)):+.1f} {_format_interval(low, high)}")
    detail = f"{claim.first} over {claim.second}, advantage (95% CI) at " + "; ".join(parts)
    if shown == len(settings):
        return Verdict(HOLDS, detail)
    why = f"reversed at {', '.join(reversed_at)}" if reversed_at else "elsewhere the interval includes 0"
    return Verdict(FAILS, f"{detail} (shown at {shown} of {len(settings)} settings; {why})")


def _decide_growth(claim: Claim, units: pd.DataFrame, rng: np.random.Generator) -> Verdict:
    """A `slower_growth` claim: the first method's vertices grow less from half to full length than the second's
    (and converge below `max_growth` when it is set)."""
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
        else (f"; {claim.first}'s growth interval ends at x{growth_high:.2f} (converging: below x{claim.max_growth:g})")
    )
    return Verdict(
        status,
        f"growth from half to full length: {claim.first} x{np.nanmean(first):.2f}, "
        f"{claim.second} x{np.nanmean(second):.2f}; difference {_format_interval(low, high)}{bound}",
    )
