"""Oracle L's curve: the one params.yaml writes, or the one `ptm calibrate` fits to the local oracle C's
measured success (`ptm.experiments.calibrate`), or the one `ptm train l` fits to the trained C's own
rollouts (the oracle L beside a learned C), as JSON fields, fitted and loaded.

The curve's reach, width and detour scale are the maximum-likelihood fit of binary outcomes against the
travel distance g and the detour g - e (ptm.models.oracles.LCurve); its ceiling p_max stays at
`oracle.max_probability` (1: a controller that starts on its target has reached it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import minimize

from ptm.config import Params
from ptm.io import ArtifactError, read_json
from ptm.models.oracles import LCurve

CURVE_FILE = "oracle_l.json"


def params_curve(params: Params, hint: bool = True) -> LCurve:
    """The curve written in params.yaml (`oracle.*`): for C with the hint (PTM) or without (SPTM)."""
    oracle = params.oracle
    if hint:
        return LCurve(oracle.max_probability, oracle.reach_m, oracle.width_m, oracle.detour_scale_m)
    return LCurve(oracle.max_probability, oracle.nohint_reach_m, oracle.nohint_width_m, oracle.detour_scale_m)


def curve_fields(curve: LCurve) -> dict[str, float]:
    """The curve as JSON fields."""
    return {
        "max_probability": curve.max_probability,
        "reach_m": curve.reach_m,
        "width_m": curve.width_m,
        "detour_scale_m": curve.detour_scale_m,
    }


def fit_curve(geodesic: np.ndarray, straight: np.ndarray, reached: np.ndarray, start: LCurve) -> LCurve:
    """Maximum-likelihood reach, width and detour scale for binary outcomes; p_max held at start's."""
    y = np.asarray(reached, dtype=float)

    def negative_log_likelihood(theta: np.ndarray) -> float:
        p = np.clip(LCurve(start.max_probability, *theta)(geodesic, straight), 1e-6, 1 - 1e-6)
        return float(-(y * np.log(p) + (1 - y) * np.log(1 - p)).sum())

    bounds = [(0.05, 30.0), (0.05, 10.0), (0.05, 50.0)]
    x0 = [
        min(max(value, low), high)
        for value, (low, high) in zip((start.reach_m, start.width_m, start.detour_scale_m), bounds)
    ]
    result = minimize(negative_log_likelihood, x0, method="L-BFGS-B", bounds=bounds)
    return LCurve(start.max_probability, *(float(value) for value in result.x))


def fit_rollouts(rollouts: pd.DataFrame, start: LCurve) -> LCurve:
    """`fit_curve` on a frame of rollouts (columns geodesic_m, straight_m, reached)."""
    return fit_curve(
        rollouts["geodesic_m"].to_numpy(), rollouts["straight_m"].to_numpy(), rollouts["reached"].to_numpy(), start
    )


def load_curve(params: Params, data_dir: Path, hint: bool = True) -> LCurve:
    """The curve the oracle L uses: the fitted one (`oracle.l_curve: fitted`) or params'.

    `hint` picks L for C with the pose hint (PTM) or without it (SPTM's image-only controller).
    """
    if params.oracle.l_curve == "params":
        return params_curve(params, hint)
    return read_curve(Path(data_dir) / "calibration" / CURVE_FILE, "curve" if hint else "curve_without_hint")


def read_curve(path: Path, key: str = "curve", missing: str = "oracle L calibration (run `ptm calibrate`)") -> LCurve:
    """The curve stored under `key` of a JSON file (`curve_fields`); `missing` says what makes the file."""
    stored = read_json(path, missing)
    try:
        curve = stored[key]
        return LCurve(
            float(curve["max_probability"]),
            float(curve["reach_m"]),
            float(curve["width_m"]),
            float(curve["detour_scale_m"]),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise ArtifactError(
            f"{path}: {key}: expected max_probability, reach_m, width_m, detour_scale_m ({exc!r})"
        ) from exc
