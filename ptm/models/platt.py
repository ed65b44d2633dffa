"""Platt scaling of the learned L: its logits mapped to the probability that the trained C reaches the target.

Section 4.1.2 trains L on C's outcomes, so the paper reads L as C's success probability and sets its
thresholds (theta_shortcut, theta_sparsify, theta_reach) in that space. A network trained with early
stopping is not calibrated: ours is overconfident, and by a different amount after every retraining, so a
fixed raw threshold meant a different distance each time. `ptm train l` rolls C out on the validation
house and fits p = sigmoid(slope * logit + intercept) to the outcomes (maximum likelihood, monotone, so L's
ranking and ROC AUC are unchanged); every navigator then reads the calibrated value.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ptm.io import ArtifactError, read_json, write_json_atomic

CALIBRATION_FILE = "calibration.json"


@dataclass(frozen=True)
class ScoreCalibration:
    """p = sigmoid(slope * logit + intercept); the identity (1, 0) leaves L's own sigmoid."""

    slope: float = 1.0
    intercept: float = 0.0

    def __call__(self, logits: np.ndarray) -> np.ndarray:
        """Calibrated probabilities of raw logits."""
        return 1.0 / (1.0 + np.exp(-(self.slope * np.asarray(logits, dtype=np.float64) + self.intercept)))


def fit_platt(logits: np.ndarray, reached: np.ndarray) -> ScoreCalibration:
    """The maximum-likelihood (unregularised) Platt scaling of `logits` against binary outcomes."""
    from sklearn.linear_model import LogisticRegression  # here: navigators import this module; sklearn loads slowly

    outcomes = np.asarray(reached).astype(int)
    if outcomes.min() == outcomes.max():
        raise ValueError(f"Platt scaling needs both outcomes; all {len(outcomes)} are {outcomes[0]}")
    model = LogisticRegression(C=np.inf).fit(np.asarray(logits, dtype=np.float64)[:, None], outcomes)
    slope = float(model.coef_[0, 0])
    if slope <= 0:
        raise ValueError(f"Platt scaling of L gave slope {slope:.3g}: L's scores rank C's outcomes backwards")
    return ScoreCalibration(slope, float(model.intercept_[0]))


def write_calibration(path: Path, calibration: ScoreCalibration, details: dict[str, Any]) -> None:
    """Write the fitted calibration and what it was fitted on (atomically)."""
    write_json_atomic(path, {**asdict(calibration), **details})


def read_calibration(path: Path) -> ScoreCalibration:
    """The calibration `ptm train l` wrote; a one-line error for a missing or malformed file."""
    stored = read_json(path, "L's calibration (run `ptm train l`)")
    try:
        calibration = ScoreCalibration(float(stored["slope"]), float(stored["intercept"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise ArtifactError(f"{path}: expected numbers slope and intercept ({exc!r})") from None
    if not (np.isfinite(calibration.slope) and calibration.slope > 0 and np.isfinite(calibration.intercept)):
        raise ArtifactError(f"{path}: slope: expected a positive finite number, got {calibration.slope}")
    return calibration
