"""`ptm train c` and `ptm train c_nohint`: imitation of the local oracle C (DAgger), then actor-critic in
the simulator."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ptm.config import Params
from ptm.data.truth import load_truths
from ptm.learn.actor_critic import ActorCriticModule
from ptm.learn.control_env import ControlHouse, LocalControlEnv, open_control_houses
from ptm.learn.fitting import finish, fit, last_metrics
from ptm.learn.imitation import ImitationData
from ptm.learn.modules import PairModule
from ptm.learn.store import embedding_tables, model_dir
from ptm.learn.views import CachedViews
from ptm.sim.house import split_houses


def control_houses(
    params: Params, data_dir: Path, split: str, with_truths: bool = False
) -> tuple[list[str], list[ControlHouse]]:
    """A split's house names and their control-task houses (with their truths, for the teacher)."""
    names = split_houses(data_dir, split)
    truths = load_truths(params, data_dir, names) if with_truths else None
    return names, open_control_houses(params, data_dir, names, embedding_tables(params, data_dir, names), truths)


def _controller_module(params: Params, network: str, pixels: bool) -> PairModule:
    networks = params.networks
    return PairModule(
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
    )


def train_controller(params: Params, data_dir: Path, network: str) -> dict[str, Any]:
    """C (`c`) or C without delta p (`c_nohint`): imitation of the local oracle C (DAgger), then actor-critic."""
    training = params.training
    with_hint = network == "c"
    names, houses = control_houses(params, data_dir, "train", with_truths=True)
    policy = _controller_module(params, network, pixels=False)
    summary: dict[str, Any] = {"network": network, "hint": with_hint}
    envs = [
        LocalControlEnv(params, houses, with_hint, seed=params.seed * 1000 + index) for index in range(training.c_envs)
    ]
    if training.c_imitation_rounds:
        passes = training.c_imitation_epochs
        data = ImitationData(
            policy,
            envs,
            training.c_imitation_steps,
            training.c_imitation_mix,
            CachedViews([house.table for house in houses]),
            training.batch_size,
            model_dir(data_dir, f"{network}_imitation") / "checkpoints" / "rounds",
            passes,
            params.seed,
        )
        trainer = fit(
            params,
            data_dir,
            f"{network}_imitation",
            policy,
            data,
            training.c_imitation_rounds * passes,
            reload_dataloaders_every_n_epochs=passes,
        )
        summary["imitation"] = {
            "rounds": training.c_imitation_rounds,
            "epochs_per_round": passes,
            "labels": len(data.samples),
            "teacher": "local oracle C",
            **last_metrics(trainer),
        }
    if training.c_updates:
        module = ActorCriticModule(
            policy,
            envs,
            training.c_updates,
            training.c_rollout_steps,
            training.c_gamma,
            training.c_entropy,
            training.learning_rate,
            seed=params.seed,
            critic_warmup=training.c_critic_warmup,
            recalibrate=not training.c_imitation_rounds,
        )
        trainer = fit(
            params,
            data_dir,
            network,
            module,
            max_epochs=1,
            every_n_train_steps=25,
            gradient_clip_val=training.c_grad_clip or None,
        )
        summary["actor_critic"] = {
            "updates": training.c_updates,
            "critic_warmup": training.c_critic_warmup,
            "env_steps": training.c_updates * training.c_rollout_steps * training.c_envs,
            **last_metrics(trainer),
        }
    for house in houses:
        house.scene.close()
    return finish(params, data_dir, network, policy, dict(policy.hparams), summary, trainer)
