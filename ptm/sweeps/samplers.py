"""The spec's sampler and pruner; the sampler is seeded anew for every trial from (spec seed, trial number).

Workers that share a study each hold their own sampler. Seeded alike, they would draw the same
thresholds for their first trials (optuna#4714: every machine, and every `--workers` process, started
with the spec's seed); seeded apart, a study's trials would depend on which worker ran them. Seeding
from the trial number, which the storage hands out once, gives distinct draws on any number of
machines, and trial k draws what it would draw on one worker, given the same finished trials before it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import optuna
from optuna.distributions import BaseDistribution
from optuna.trial import FrozenTrial, TrialState

from ptm.sweeps.spec import SweepSpec


def _base_sampler(name: str, seed: int) -> optuna.samplers.BaseSampler:
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if name == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=seed)
    return optuna.samplers.TPESampler(seed=seed, multivariate=True)


def trial_seed(seed: int, number: int) -> int:
    """The sampler seed of trial `number` in a study seeded `seed`."""
    return int(np.random.SeedSequence([seed, number]).generate_state(1)[0])


class PerTrialSeedSampler(optuna.samplers.BaseSampler):
    """A sampler rebuilt before each trial with `trial_seed(seed, trial number)`; otherwise the inner sampler."""

    def __init__(self, build: Callable[[int], optuna.samplers.BaseSampler], seed: int) -> None:
        self._build, self._seed = build, seed
        self._inner = build(seed)

    def before_trial(self, study: optuna.Study, trial: FrozenTrial) -> None:
        """Reseed for this trial, then let the inner sampler prepare."""
        self._inner = self._build(trial_seed(self._seed, trial.number))
        self._inner.before_trial(study, trial)

    def infer_relative_search_space(self, study: optuna.Study, trial: FrozenTrial) -> dict[str, BaseDistribution]:
        """The inner sampler's relative search space."""
        return self._inner.infer_relative_search_space(study, trial)

    def sample_relative(
        self, study: optuna.Study, trial: FrozenTrial, search_space: dict[str, BaseDistribution]
    ) -> dict[str, Any]:
        """The inner sampler's relative draws."""
        return self._inner.sample_relative(study, trial, search_space)

    def sample_independent(
        self, study: optuna.Study, trial: FrozenTrial, param_name: str, param_distribution: BaseDistribution
    ) -> Any:
        """The inner sampler's independent draw."""
        return self._inner.sample_independent(study, trial, param_name, param_distribution)

    def after_trial(
        self, study: optuna.Study, trial: FrozenTrial, state: TrialState, values: Sequence[float] | None
    ) -> None:
        """The inner sampler's bookkeeping."""
        self._inner.after_trial(study, trial, state, values)

    def reseed_rng(self) -> None:
        """Reseed the inner sampler at random (Optuna calls this for threads of one process)."""
        self._inner.reseed_rng()


def make_sampler(spec: SweepSpec) -> optuna.samplers.BaseSampler:
    """The spec's sampler, seeded per trial."""
    name = spec.sampler.name
    return PerTrialSeedSampler(lambda seed: _base_sampler(name, seed), spec.sampler.seed)


def make_pruner(spec: SweepSpec) -> optuna.pruners.BasePruner:
    """Median pruning over houses, or none."""
    return (
        optuna.pruners.MedianPruner(n_startup_trials=2) if spec.pruner.name == "median" else optuna.pruners.NopPruner()
    )
