"""Does C use its images? `ptm diagnose c-vision`: `ptm.experiments.control_probes`' runs on the test houses, as JSON.

Each probe's success by distance comes with the project's bootstrap interval (`ptm.experiments.intervals`: pairs
resampled within houses, as the report resamples the `c_vision` experiment's units), its pair count, the share
reached when the target lay ahead of the start and behind it, and the share of its steps that met an obstacle.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ptm.config import Params
from ptm.experiments.control_probes import (
    DISTANCES_M,
    PROBES,
    TOLERANCE_M,
    ProbeOutcomes,
    probe_outcomes,
    probe_units,
)
from ptm.experiments.intervals import cell_intervals
from ptm.experiments.result import units_frame
from ptm.sim.house import split_houses


def summarize(outcomes: ProbeOutcomes, probe: str, seed: int = 0) -> dict[str, Any]:
    """Success in percent by distance (`"0.5"`, `"1"`, ...), with its 95 % interval and pair count, also split
    by whether the target lay ahead of the start (within 90 degrees of its heading) or behind, and the share of
    steps that met an obstacle."""
    run, ahead = outcomes.runs[probe], outcomes.ahead
    distances = np.array([pair.distance_m for pair in outcomes.pairs])
    intervals = cell_intervals(units_frame(probe_units(outcomes, probe)), seed)
    out: dict[str, Any] = {}
    for centre in DISTANCES_M:
        key = f"{centre:g}"
        chosen = distances == centre
        count = int(chosen.sum())
        cell = intervals[np.isclose(intervals["setting"], centre)]
        out[key] = 100.0 * float(run.reached[chosen].mean()) if count else None
        out[f"{key}_interval"] = [float(cell["ci_low"].iloc[0]), float(cell["ci_high"].iloc[0])] if count else None
        out[f"{key}_pairs"] = count
        out[f"{key}_collisions_per_step"] = run.collisions_per_step(chosen)
        for side, mask in (("ahead", ahead), ("behind", ~ahead)):
            part = chosen & mask
            out[f"{key}_{side}"] = 100.0 * float(run.reached[part].mean()) if part.any() else None
    return out


def vision_diagnosis(
    params: Params,
    data_dir: Path,
    probes: tuple[str, ...] = PROBES,
    per_distance: int | None = None,
    workers: int = 1,
) -> dict[str, Any]:
    """Every probe's success by distance on the test houses' pairs (`summarize`)."""
    houses = split_houses(Path(data_dir), "test")
    outcomes = probe_outcomes(params, data_dir, houses, probes, per_distance, workers)
    out: dict[str, Any] = {
        "houses": outcomes.names,
        "pairs": len(outcomes.pairs),
        "budget_steps": params.training.c.budget_steps,
        "success_radius_m": params.nav.success_radius_m,
        "tolerance_m": TOLERANCE_M,
        "target_ahead_fraction": float(outcomes.ahead.mean()) if len(outcomes.pairs) else None,
    }
    for probe in outcomes.runs:
        out[probe] = summarize(outcomes, probe, params.seed)
    return out
