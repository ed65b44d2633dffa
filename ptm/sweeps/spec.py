"""Study specs (`sweeps/<name>.yaml`): which experiment and method a trial runs, what it searches and optimises.

A trial sets the method's thresholds (theta_shortcut, theta_sparsify, theta_reach, and the visual fix's gate
theta_fix; for SPTM s_reach as `reach` and s_local as `local`) to sampled values and
runs the experiment's evaluator on the validation houses (`scenes: val`), never on the test houses the
report's tables use.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from ptm.errors import InputError
from ptm.experiments.spec import SWEPT_THRESHOLDS, SpecError, load_named_spec


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Range(_Strict):
    """A threshold's search interval."""

    low: float = Field(gt=0.0, lt=1.0)
    high: float = Field(gt=0.0, lt=1.0)
    log: bool = False

    @model_validator(mode="after")
    def _ordered(self) -> Range:
        if not self.low < self.high:
            raise InputError(f"empty or inverted range: low {self.low} must be below high {self.high}")
        return self


class Search(_Strict):
    """The thresholds a trial samples (at least one)."""

    shortcut: Range | None = None
    sparsify: Range | None = None
    reach: Range | None = None
    fix: Range | None = None  # the visual fix's gate, an L value (nav.fix.gate_l for the learned L)
    local: Range | None = None  # SPTM's s_local (its s_reach is `reach`)

    @model_validator(mode="after")
    def _some(self) -> Search:
        if not self.ranges():
            raise InputError(f"name at least one of {', '.join(SWEPT_THRESHOLDS)}")
        return self

    def ranges(self) -> dict[str, Range]:
        """The searched thresholds by name."""
        return {name: value for name in SWEPT_THRESHOLDS if (value := getattr(self, name)) is not None}


class Objective(_Strict):
    """One value a trial returns: the mean over houses and lengths of a column of the experiment's table
    (`spl` and `soft_spl` are fractions; soft SPL credits progress towards the goal, so it still ranks
    trials where few episodes succeed)."""

    metric: Literal["success_pct", "spl", "soft_spl", "vertices"]
    direction: Literal["maximize", "minimize"]


class Sampler(_Strict):
    name: Literal["tpe", "random", "nsga2"] = "tpe"
    seed: int = Field(default=0, ge=0)


class Pruner(_Strict):
    name: Literal["median", "none"] = "median"


class Heartbeat(_Strict):
    """RDB storage heartbeats: a RUNNING trial silent for `grace_s` belongs to a dead worker."""

    interval_s: int = Field(default=10, ge=1)
    grace_s: int = Field(default=30, ge=2)


class SweepSpec(_Strict):
    """One Optuna study."""

    name: str
    experiment: str = Field(description="the experiment (experiments/<name>.yaml) a trial runs")
    method: str = Field(description="the id of the PTM method whose thresholds a trial sets")
    scenes: str | list[str] = Field(default="val", description="where trials run: the validation split")
    lengths: list[int] | Literal["longest"] | None = Field(
        default=None, description="exploration lengths: a list, `longest` (the profile's longest), or the experiment's"
    )
    search: Search
    objectives: list[Objective] = Field(min_length=1, max_length=2)
    sampler: Sampler = Sampler()
    pruner: Pruner = Pruner()
    trials: int = Field(ge=1)
    heartbeat: Heartbeat = Heartbeat()

    @property
    def directions(self) -> list[Literal["maximize", "minimize"]]:
        """Optuna's study directions."""
        return [objective.direction for objective in self.objectives]


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and check a study spec; every problem is one line naming the file and key."""
    path = Path(path)
    spec = load_named_spec(path, SweepSpec, "study spec (see sweeps/ for the shipped ones)")
    if spec.scenes == "test" or (
        isinstance(spec.scenes, list) and any(name.startswith("test_") for name in spec.scenes)
    ):
        raise SpecError(
            f"{path}: scenes: trials never run on the test houses the report's tables use (got {spec.scenes!r})"
        )
    if spec.pruner.name != "none" and len(spec.objectives) > 1:
        raise SpecError(f"{path}: pruner: Optuna prunes single-objective studies only (use name: none)")
    return spec
