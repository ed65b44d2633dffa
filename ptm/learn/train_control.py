"""`ptm train c` and `ptm train c_nohint`: imitation of the local oracle C (DAgger), then actor-critic in
the simulator."""

from __future__ import annotations

from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import pytorch_lightning as pl

from ptm.config import Params, TrainingParams
from ptm.data.ground_truth import GroundTruth
from ptm.learn.actor_critic import ActorCriticModule
from ptm.learn.control_env import ControlHouse, control_houses
from ptm.learn.env_group import ControlEnvs, EnvGroup, env_workers
from ptm.learn.fitting import Saving, finish, fit, last_metrics
from ptm.learn.imitation import DrivenHouses, ImitationData, RoundNorms
from ptm.learn.modules import PairModule, PairSpec
from ptm.learn.rollouts import PairTasks, draw_pairs
from ptm.learn.samples import view_depth_table
from ptm.learn.store import model_dir
from ptm.learn.views import CachedViews, ViewDepths


def _controller_module(params: Params, network: str, pixels: bool) -> PairModule:
    networks = params.networks
    return PairModule(
        PairSpec(
            network,
            networks.c_directions,
            networks.embedding,
            networks.hidden,
            4,
            pose=True,
            encoder_width=networks.encoder_width,
            end_to_end=pixels,
            learning_rate=params.training.learning_rate,
            control=True,
            raw_views=networks.c_raw_views,
            depth=networks.c_depth_weight,
            depth_bins=networks.encoder_depth_bins,
        )
    )


def depth_labels(params: Params, houses: list[ControlHouse]) -> ViewDepths | None:
    """The houses' view depth labels when C reads free distances (`networks.c_depth_weight` above 0), else None."""
    return view_depths(params, houses) if params.networks.c_depth_weight else None


def view_depths(params: Params, houses: list[ControlHouse]) -> ViewDepths:
    """The houses' view depth labels (the encoder's: `networks.encoder_depth_*`) by (house, node, bin)."""
    networks = params.networks
    return ViewDepths(
        [
            view_depth_table(
                cast(GroundTruth, house.truth),  # imitation opens its houses with their truths
                networks.heading_bins,
                params.camera.view_fov_deg,
                networks.encoder_depth_bins,
                networks.encoder_depth_max_m,
            )
            for house in houses
        ]
    )


VALIDATION_SALT = 0xC0DE  # the validation pairs' draw, apart from every other draw of pairs


def imitation_validates(training: TrainingParams) -> bool:
    """Whether imitation's rounds are followed by a drive on the validation houses."""
    return bool(training.c.imitation.rounds and training.c.imitation.validation_steps)


def actor_critic_validates(training: TrainingParams) -> bool:
    """Whether actor-critic keeps its update with the best validation-house success."""
    return bool(training.c.actor_critic.updates and training.c.actor_critic.validation_pairs)


def validation_tasks(params: Params, houses: list[ControlHouse], names: list[str], with_hint: bool) -> PairTasks | None:
    """Actor-critic's validation: `training.c.actor_critic.validation_pairs` pairs on the validation houses, drawn as C's
    tasks are (at most `training.c.max_distance_m` apart), run as Table 5 runs them (None: no validation)."""
    training = params.training
    if not (actor_critic_validates(training) and houses):
        return None
    per_house = -(-training.c.actor_critic.validation_pairs // len(houses))
    pairs = draw_pairs(params, houses, names, per_house, training.c.max_distance_m, VALIDATION_SALT)
    truths = [cast(GroundTruth, house.truth) for house in houses]  # opened with their truths
    return PairTasks(params, houses, truths, pairs, training.c.budget_steps, with_hint)


def train_controller(params: Params, data_dir: Path, network: str) -> dict[str, Any]:
    """C (`c`) or C without delta p (`c_nohint`): imitation of the local oracle C (DAgger), then actor-critic."""
    training = params.training
    _, houses = control_houses(params, data_dir, "train", with_truths=True)
    policy = _controller_module(params, network, pixels=False)
    validating = imitation_validates(training) or actor_critic_validates(training)
    held_out = control_houses(params, data_dir, "val", with_truths=True) if validating else ([], [])
    with ExitStack() as groups:
        summary, trainer = _imitate_then_refine(params, data_dir, network, policy, houses, held_out, groups)
    for house in houses + held_out[1]:
        house.scene.close()
    return finish(params, data_dir, network, policy, dict(policy.hparams), summary, trainer)


def _env_group(
    params: Params,
    data_dir: Path,
    split: str,
    with_hint: bool,
    seeds: range,
    houses: list[ControlHouse],
    groups: ExitStack,
) -> EnvGroup:
    """C's training environments of a split, one per seed, stepped by `parallel.env_workers` processes."""
    envs = ControlEnvs(params, data_dir, split, with_hint, tuple(seeds))
    return groups.enter_context(EnvGroup.started(envs, houses, env_workers(params)))


@dataclass(frozen=True)
class ControlFit:
    """What C's two fits share: the network, its training houses and environments, and the held-out houses."""

    params: Params
    data_dir: Path
    network: str
    policy: PairModule
    houses: list[ControlHouse]
    envs: EnvGroup
    held_out: tuple[list[str], list[ControlHouse]]  # the validation houses' names and the houses

    @property
    def with_hint(self) -> bool:
        """Whether this C takes delta p."""
        return self.network == "c"


def _imitate_then_refine(
    params: Params,
    data_dir: Path,
    network: str,
    policy: PairModule,
    houses: list[ControlHouse],
    held_out: tuple[list[str], list[ControlHouse]],
    groups: ExitStack,
) -> tuple[dict[str, Any], pl.Trainer]:
    """Imitation's rounds, then actor-critic, on environments that live as long as `groups`; the summary of
    both and the last fit's trainer."""
    training, first = params.training, params.seed * 1000
    envs = _env_group(params, data_dir, "train", network == "c", range(first, first + training.c.envs), houses, groups)
    job = ControlFit(params, data_dir, network, policy, houses, envs, held_out)
    summary: dict[str, Any] = {"network": network, "hint": job.with_hint}
    if training.c.imitation.rounds:
        summary["imitation"], trainer = _imitate(job, groups)
    if training.c.actor_critic.updates:
        summary["actor_critic"], trainer = _refine(job)
    return summary, trainer


def _imitate(job: ControlFit, groups: ExitStack) -> tuple[dict[str, Any], pl.Trainer]:
    """Imitation's rounds (DAgger on the local oracle C), each followed by a drive on the validation houses when
    they are asked for; its summary and trainer."""
    params, training = job.params, job.params.training
    held_out_names, houses_held_out = job.held_out
    passes, first = training.c.imitation.epochs, params.seed * 1000
    driven = houses_held_out if imitation_validates(training) else []  # the houses C drives after each round
    driven_seeds = range(first + 500, first + 500 + (min(training.c.envs, 16) if driven else 0))
    validation = (
        DrivenHouses(
            _env_group(params, job.data_dir, "val", job.with_hint, driven_seeds, driven, groups),
            CachedViews([house.table for house in driven]),
            depth_labels(params, driven),
        )
        if driven
        else None
    )
    data = ImitationData(
        job.policy,
        DrivenHouses(job.envs, CachedViews([house.table for house in job.houses]), depth_labels(params, job.houses)),
        training.c.imitation,
        training.batch_size,
        model_dir(job.data_dir, f"{job.network}_imitation") / "checkpoints" / "rounds",
        params.seed,
        validation,
    )
    trainer = fit(
        params,
        job.data_dir,
        f"{job.network}_imitation",
        job.policy,
        data,
        training.c.imitation.rounds * passes,
        callbacks=[RoundNorms(data)],
        reload_dataloaders_every_n_epochs=passes,
        check_val_every_n_epoch=passes,
        num_sanity_val_steps=0,  # a sanity pass would collect round 0's held-out states before any training
    )
    summary = {
        "rounds": training.c.imitation.rounds,
        "epochs_per_round": passes,
        "labels": len(data.samples),
        "teacher": "local oracle C",
        "validation_houses": held_out_names if imitation_validates(training) else [],
        **last_metrics(trainer),
    }
    return summary, trainer


def _refine(job: ControlFit) -> tuple[dict[str, Any], pl.Trainer]:
    """Actor-critic after imitation (or alone), keeping its best validated update when it validates; its summary
    and trainer."""
    params, schedule = job.params, job.params.training.c.actor_critic
    held_out_names, houses_held_out = job.held_out
    module = ActorCriticModule(
        job.policy,
        job.envs,
        schedule,
        params.training.learning_rate,
        seed=params.seed,
        recalibrate=not params.training.c.imitation.rounds,
        validation=validation_tasks(params, houses_held_out, held_out_names, job.with_hint),
    )
    selecting = module.validation is not None
    trainer = fit(
        params,
        job.data_dir,
        job.network,
        module,
        max_epochs=1,
        saving=Saving(every_n_train_steps=25, keep_best=("val_success", "max") if selecting else None),
        gradient_clip_val=schedule.grad_clip or None,
        val_check_interval=min(schedule.validation_every, schedule.updates) if selecting else None,
        num_sanity_val_steps=0,
    )
    validation = {"houses": held_out_names, "pairs": schedule.validation_pairs, "every": schedule.validation_every}
    summary = {
        "updates": schedule.updates,
        "critic_warmup": schedule.critic_warmup,
        "env_steps": schedule.updates * schedule.rollout_steps * params.training.c.envs,
        "validation": validation if selecting else None,
        **last_metrics(trainer),
    }
    return summary, trainer
