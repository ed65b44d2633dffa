"""What each pipeline stage has to do under a profile, from params alone: its counts and one cost driver.

A stage's `counts` are the numbers a person plans with (panoramas, exploration steps, labelled pairs,
episodes); `driver` is the one product of them its time is taken to grow with (panoramas times pixels,
episodes times the step budget, ...), so a time measured on one profile scales to another by the ratio of
drivers. `parallel` is how many independent items the stage fans out over (houses, trials), the most
workers it can keep busy. Stage names are the ones the verbs write their metrics under.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ptm.config import Params
from ptm.experiments.spec import ExperimentSpec, load_experiment, resolve_lengths
from ptm.sweeps.spec import load_sweep

PIPELINE_SWEEPS = ("pipeline", "sptm")  # the studies dvc.yaml runs: its stages `sweep` and `sweep_sptm`
TRAINED_HEADS = ("train-r", "train-sptm_retrieval", "train-sptm_locomotion")  # head_samples x head_epochs each
BY_SEQUENCE = frozenset({"navigation", "connectivity", "localization", "map_size"})  # evaluators that repeat their
# work on every exploration sequence of a house, each sequence a share of its own (`Evaluation.per_house`)


@dataclass(frozen=True)
class StageWork:
    """One stage's work under a profile."""

    stage: str
    driver: float  # what its time grows with (units of `driver_unit`)
    driver_unit: str
    parallel: int  # independent items it fans out over (1: one process, or torch's threads)
    counts: Mapping[str, float] = field(default_factory=dict)


def split_sizes(params: Params) -> dict[str, int]:
    """Houses per split, the imported meshes included."""
    world = params.world
    meshes: dict[str, int] = {}
    for mesh in world.meshes:
        meshes[mesh.split] = meshes.get(mesh.split, 0) + 1
    return {"train": world.train_houses, "test": world.test_houses, "val": world.validation_houses, **meshes}


def nodes_per_house(params: Params) -> float:
    """Lattice nodes a generated house is expected to hold: its mean floor area over the spacing squared (walls
    and furniture take a share the measured unit cost absorbs, as it does for the imported meshes)."""
    world = params.world
    return (world.min_area_m2 + world.max_area_m2) / 2 / params.render.lattice_spacing_m**2


def _scene_houses(scenes: str | list[str], sizes: Mapping[str, int]) -> int:
    return len(scenes) if isinstance(scenes, list) else sizes.get(scenes, 0)


def evaluation_shares(spec: ExperimentSpec, params: Params, houses: int) -> int:
    """The independent shares an evaluation fans out over: its houses, or each house's sequences."""
    return houses * (params.explore.sequences_per_house if spec.evaluator in BY_SEQUENCE else 1)


def evaluation_work(
    spec: ExperimentSpec, params: Params, sizes: Mapping[str, int], scenes: str | list[str] | None = None
) -> float:
    """An experiment's cost driver over its methods and shares: the maps it builds (each new vertex is scored
    against every earlier one, so a map of length T costs about T^2), plus what its evaluator repeats on
    them (episodes x step budget for navigation, controller pairs x step budget for Table 5 and c_vision)."""
    houses = _scene_houses(scenes or spec.scenes, sizes)
    lengths = resolve_lengths(spec.lengths, params.explore.lengths)
    methods = len(spec.methods)
    if spec.evaluator in ("controller", "vision"):
        return methods * houses * params.training.table5_pairs_per_house * params.training.c.budget_steps
    shares = evaluation_shares(spec, params, houses)
    maps = methods * shares * sum(length**2 for length in lengths)
    if spec.evaluator == "navigation":
        return maps + methods * len(lengths) * shares * params.nav.episodes_per_house * params.nav.step_budget
    return maps


def _data_work(params: Params, sizes: Mapping[str, int]) -> list[StageWork]:
    """The stages that build the houses and their data: envs, render, explore, truth, calibrate."""
    houses, train = sum(sizes.values()), sizes["train"]
    nodes = houses * nodes_per_house(params)
    camera, explore, budget = params.camera, params.explore, params.training.c.budget_steps
    exploration_steps = houses * explore.sequences_per_house * explore.sequence_length
    trajectory_steps = houses * explore.trajectories_per_house * explore.max_trajectory_steps
    return [
        StageWork("envs", houses, "houses", houses, {"houses": houses}),
        StageWork(
            "render", nodes * camera.pano_height * camera.pano_width, "panorama pixels", houses, {"panoramas": nodes}
        ),
        StageWork(
            "explore",
            exploration_steps + trajectory_steps,
            "steps",
            houses,
            {"exploration_steps": exploration_steps, "trajectories": houses * explore.trajectories_per_house},
        ),
        StageWork("truth", houses * nodes_per_house(params) ** 2, "node pairs", houses, {"lattice_nodes": nodes}),
        StageWork(
            "calibrate",
            train * params.oracle.calibration_pairs_per_house * budget,
            "rollout steps",
            train,
            {"pairs": train * params.oracle.calibration_pairs_per_house},
        ),
    ]


def _training_work(params: Params, sizes: Mapping[str, int]) -> list[StageWork]:
    """The training stages: the encoder, its embeddings, C (with and without the hint), L, the heads, the locator."""
    training, view_pixels, train = params.training, params.camera.view_size**2, sizes["train"]
    nodes = sum(sizes.values()) * nodes_per_house(params)
    imitation_labels = training.c.imitation.rounds * training.c.imitation.steps
    imitation_passes = training.c.imitation.epochs * imitation_labels * (training.c.imitation.rounds + 1) / 2
    actor_critic_steps = training.c.actor_critic.updates * training.c.envs * training.c.actor_critic.rollout_steps
    l_rollout_steps = (training.l.label_pairs + training.l.calibration_pairs) * training.c.budget_steps
    head_passes = training.head_samples * training.head_epochs
    return [
        StageWork(
            "train-encoder",
            training.encoder_samples * training.encoder_epochs * view_pixels,
            "sample pixels",
            1,
            {"samples": training.encoder_samples, "epochs": training.encoder_epochs},
        ),
        StageWork("train-embeddings", nodes * view_pixels, "panorama view pixels", 1, {"panoramas": nodes}),
        *(
            StageWork(
                stage,
                imitation_passes + actor_critic_steps,
                "labels passed + env steps",
                1,
                {"imitation_labels": imitation_labels, "actor_critic_steps": actor_critic_steps},
            )
            for stage in ("train-c", "train-c_nohint")
        ),
        StageWork(
            "train-l",
            l_rollout_steps + (training.l.pretrain_samples + training.l.label_pairs) * training.head_epochs,
            "rollout steps + samples passed",
            1,
            {"labels": training.l.label_pairs, "calibration_pairs": training.l.calibration_pairs},
        ),
        *(
            StageWork(stage, head_passes, "samples passed", 1, {"samples": training.head_samples})
            for stage in TRAINED_HEADS
        ),
        StageWork(
            "train-locator",
            train * training.locator.pairs_per_house * training.locator.epochs,
            "samples passed",
            1,
            {"samples": train * training.locator.pairs_per_house},
        ),
    ]


def _evaluation_work(params: Params, sizes: Mapping[str, int], experiments: Path, sweeps: Path) -> list[StageWork]:
    """One stage per experiment of `experiments`, the report, then the pipeline's sweeps."""
    stages = []
    specs = {path.stem: load_experiment(path) for path in sorted(Path(experiments).glob("*.yaml"))}
    for name, spec in specs.items():
        shares = evaluation_shares(spec, params, _scene_houses(spec.scenes, sizes))
        lengths = len(resolve_lengths(spec.lengths, params.explore.lengths))
        episodes = len(spec.methods) * lengths * shares * params.nav.episodes_per_house
        counts = {"episodes": episodes} if spec.evaluator == "navigation" else {}
        stages.append(StageWork(name, evaluation_work(spec, params, sizes), "evaluated steps", shares, counts))
    stages.append(StageWork("report", 1.0, "report", 1))  # reads MLflow and draws: about the same on any profile
    for name in PIPELINE_SWEEPS:
        sweep = load_sweep(Path(sweeps) / f"{name}.yaml")
        swept = specs[sweep.experiment]
        one = swept.model_copy(
            update={"methods": [swept.method(sweep.method)], "lengths": sweep.lengths or swept.lengths}
        )
        stages.append(
            StageWork(
                f"sweep-{name}",
                sweep.trials * evaluation_work(one, params, sizes, sweep.scenes),
                "vertex pairs + steps",
                sweep.trials,
                {"trials": sweep.trials},
            )
        )
    return stages


def profile_work(params: Params, experiments: Path, sweeps: Path) -> list[StageWork]:
    """Every stage's work under `params`: `experiments/*.yaml` and `sweeps/pipeline.yaml` as the pipeline runs."""
    sizes = split_sizes(params)
    return [
        *_data_work(params, sizes),
        *_training_work(params, sizes),
        *_evaluation_work(params, sizes, experiments, sweeps),
    ]
