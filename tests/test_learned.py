"""The learned networks on the micro world: cache, shapes, training, checkpoints, the control task."""

import json
import math
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
import pytorch_lightning as pl
import torch

from ptm.cli import main
from ptm.config import load_params, updated
from ptm.data.obs_store import INDEX, ObservationStore
from ptm.data.observations import Observation
from ptm.data.truth import load_truths
from ptm.diagnose.l_ceiling import outcome_ceiling
from ptm.diagnose.r_alignment import aligned_rotation, pixel_aligned_rotation
from ptm.experiments.paper import load_paper
from ptm.experiments.registry import evaluate
from ptm.experiments.spec import load_experiment
from ptm.io import ArtifactError, read_json, read_npz, write_json_atomic, write_npz_atomic
from ptm.learn.control_env import ENV_ID, LocalControlEnv, control_houses
from ptm.learn.embeddings import EmbeddingObserver, to_tensor
from ptm.learn.fitting import Saving, fit
from ptm.learn.held_out import error_by_distance, reachability_auc
from ptm.learn.modules import PairModule, PairSpec, RotationModule, RotationSpec, SamplesDataModule
from ptm.learn.parallel_rollouts import RolloutSetting, run_pairs_in_workers
from ptm.learn.rollouts import PairTasks, draw_pairs, run_pairs
from ptm.learn.samples import panorama_requests, reach_curve_samples, teacher_path
from ptm.learn.store import embedding_tables, load_weights, model_dir, weights_path
from ptm.learn.train import train
from ptm.learn.train_control import validation_tasks
from ptm.learn.train_reach import label_reachability, pair_samples
from ptm.learn.views import CachedViews
from ptm.models.inputs import network_view_indices, round_offsets
from ptm.models.l_curve import load_curve
from ptm.models.learned import LearnedRotation
from ptm.models.networks import ViewEncoder
from ptm.sim.camera import ViewCutter, roll
from ptm.sim.geometry import Pose, wrap_angle
from ptm.sim.house import split_houses
from tests.conftest import REPO


def test_cache_lookup_is_the_encoder_on_the_rolled_panorama(micro_learned, micro_trained):
    root, house = micro_trained["root"], micro_trained["houses"][-1]
    table = embedding_tables(micro_learned, root, [house])[house]
    encoder = load_weights(weights_path(root, "encoder"), "encoder", ViewEncoder)
    store = ObservationStore.open(root / "obs" / house)
    cutter, bins = ViewCutter(micro_learned.camera), table.bins
    for node, step in ((0, 3), (len(table.lattice) - 1, bins - 5)):
        x, y = table.lattice.positions[node]
        heading = 2 * math.pi * step / bins
        views = cutter.views(roll(store.panorama(node), heading))
        with torch.no_grad():
            direct = encoder(to_tensor(views)).numpy()
        assert np.allclose(table.lookup(x, y, heading, 4), direct, atol=2e-2 * np.abs(direct).max())
        row = EmbeddingObserver(table).observe(Pose(x, y, heading)).embedding
        assert np.allclose(row[network_view_indices(bins, 4)].astype(np.float32), table.lookup(x, y, heading, 4))


@pytest.mark.parametrize("bins,rounds", [(16, 2), (64, 3)])
def test_narrowing_reaches_every_rotation_within_half_a_bin(bins, rounds):
    for rotation in range(bins):
        centres, choices = teacher_path(rotation, bins, rounds)
        final = centres[-1] + round_offsets(rounds - 1, bins)[choices[-1]]
        gap = abs(final - rotation) % bins
        assert min(gap, bins - gap) == 0, (rotation, centres, choices)


def _smooth_row(bins: int) -> np.ndarray:
    """An embedding row whose views change smoothly with direction, as real ones do: (cos, sin) of it, 4 times."""
    angles = 2 * np.pi * np.arange(bins) / bins
    return np.stack([np.cos(angles), np.sin(angles)] * 4, axis=1).astype(np.float32)


def _matching_scorer(dim):
    """R's head as it would be if perfect, on rows of (cos, sin) of the view direction: scores each stacked
    [candidate; front; ...] row by how near the candidate lies to the front view's direction, a hair
    counter-clockwise of it (candidates stand for half-open intervals)."""
    turn = np.array([[np.cos(1e-3), np.sin(1e-3)], [-np.sin(1e-3), np.cos(1e-3)]])

    def score(stacked):
        candidate, front = stacked[:, :dim], stacked[:, dim : 2 * dim]
        nudged = (front.reshape(len(front), -1, 2) @ turn).reshape(front.shape)
        return -((candidate - nudged) ** 2).sum(1, keepdims=True)

    return score


@pytest.mark.parametrize("matched", [1, 2, 4])
def test_learned_rotation_recovers_known_rolls_exactly(matched):
    bins = 64
    rotation = LearnedRotation(
        RotationModule(RotationSpec(embedding=8, hidden=8, rounds=3, bins=bins, matched_views=matched))
    )
    rotation.scorer = _matching_scorer(8)
    panorama = _smooth_row(bins)
    a = Observation(None, Pose(0, 0, 0), panorama)
    shifts = (0, 1, 7, 16, 33, 63)
    others = [Observation(None, Pose(0, 0, 0), np.roll(panorama, -shift, axis=0)) for shift in shifts]
    for shift, b in zip(shifts, others):
        assert math.isclose(rotation.rotation(a, b) % (2 * math.pi), 2 * math.pi * shift / bins, abs_tol=1e-9)
    assert rotation.rotations([(a, b) for b in others]) == [rotation.rotation(a, b) for b in others]  # batched
    for shift, b in zip(shifts, others):  # the other way round: one b asked about by many views, and kept by them
        assert math.isclose(wrap_angle(rotation.rotation(b, a) + 2 * math.pi * shift / bins), 0.0, abs_tol=1e-9)


def test_matched_views_find_a_roll_that_b_s_front_view_alone_cannot_show():
    bins = 64
    panorama = _smooth_row(bins)
    a = Observation(None, Pose(0, 0, 0), panorama)
    shifts = (1, 7, 16, 33, 63)
    others = []
    for shift in shifts:
        row = np.roll(panorama, -shift, axis=0)
        row[0] = 0.0  # B's front view shows nothing: every candidate matches it equally badly
        others.append(Observation(None, Pose(0, 0, 0), row))
    estimates = {}
    for matched in (1, 4):
        rotation = LearnedRotation(
            RotationModule(RotationSpec(embedding=8, hidden=8, rounds=3, bins=bins, matched_views=matched))
        )
        rotation.scorer = _matching_scorer(8)
        estimates[matched] = [estimate % (2 * math.pi) for estimate in rotation.rotations([(a, b) for b in others])]
    truth = [2 * math.pi * shift / bins for shift in shifts]
    assert np.allclose(estimates[4], truth, atol=1e-9)
    assert not np.isclose(estimates[1], truth, atol=1e-9).any()


def test_r_matched_views_must_divide_the_heading_bins():
    with pytest.raises(ValueError, match="matched_views"):
        RotationModule(RotationSpec(embedding=8, hidden=8, rounds=2, bins=16, matched_views=3))


def test_rotation_errors_are_split_by_how_far_apart_the_panoramas_are():
    errors = pd.DataFrame(
        {"distance_m": [0.0, 0.0, 0.25, 0.3, 0.5, 0.9, 1.0], "error_deg": [1.0, 3.0, 10.0, 20.0, 7.0, 40.0, 60.0]}
    )
    bands = error_by_distance(errors)
    assert list(bands) == ["0 m", "(0, 0.3] m", "(0.3, 0.6] m", "(0.6, 1] m"]
    assert [band["pairs"] for band in bands.values()] == [2, 2, 1, 2]
    assert [band["median_error_deg"] for band in bands.values()] == [2.0, 15.0, 7.0, 50.0]
    assert error_by_distance(errors[errors.distance_m > 0])["0 m"] == {"pairs": 0, "median_error_deg": None}


def _loss(module, data):
    """Mean training loss over the samples, batch norm on batch statistics (as in the optimiser's steps)."""
    module.train()
    with torch.no_grad():
        losses = [module._step(batch, "val") for batch in data.train_dataloader()]
    return float(np.mean([loss.item() for loss in losses]))


@pytest.mark.parametrize("network", ["r", "l", "sptm_retrieval", "sptm_locomotion", "c"])
def test_each_network_has_its_shapes_and_a_falling_loss(micro_learned, micro_trained, tmp_path, network):
    root = micro_trained["root"]
    trained = load_weights(weights_path(root, network), network, RotationModule if network == "r" else PairModule)
    fresh = type(trained).from_hparams(trained.hparams)
    houses = split_houses(root, "train")
    source = CachedViews([embedding_tables(micro_learned, root, houses)[name] for name in houses])
    if network == "r":
        from ptm.learn.train_rotation import rotation_set

        assert trained.hparams.matched_views == micro_learned.networks.r_matched_views == 4  # estimates as params say
        _, samples = rotation_set(micro_learned, root, "train", 256, "loss-test")
    else:
        from ptm.learn import samples as sampling

        truth = load_truths(micro_learned, root, houses)[0]
        rows = pd.read_parquet(root / "explore" / houses[0] / "exploration.parquet")
        rng = np.random.default_rng(5)
        if network == "sptm_retrieval":
            samples = sampling.sptm_retrieval_samples(truth, 0, rows, 256, 16, 20, 100, rng)
        elif network == "sptm_locomotion":
            samples = sampling.sptm_locomotion_samples(truth, 0, rows, 256, 16, 5, rng)
        elif network == "c":  # the teacher's labels, as imitation collects them
            from ptm.learn.imitation import collect_round

            _, control = control_houses(micro_learned, root, "train", with_truths=True)
            envs = [LocalControlEnv(micro_learned, control, True, seed=seed) for seed in range(8)]
            samples = collect_round(trained, envs, 256, 1.0, seed=5)
        else:
            samples = pair_samples(
                pd.read_parquet(model_dir(root, "l") / "l_labels.parquet"), 16, trained.hparams.views
            )
    data = SamplesDataModule(samples, source, 64, seed=0)
    batch = next(iter(data.train_dataloader()))
    views = batch["views"]
    outputs = fresh(views, batch["round"]) if network == "r" else fresh(views, batch["extra"])
    assert outputs.shape == (64, {"r": 4, "l": 1, "sptm_retrieval": 1, "sptm_locomotion": 3, "c": 4}[network])
    before = _loss(fresh, data)
    optimiser = torch.optim.Adam(fresh.parameters(), lr=3e-3)
    fresh.train()
    for _ in range(16):
        for batch in data.train_dataloader():
            optimiser.zero_grad()
            fresh._step(batch, "train").backward()
            optimiser.step()
    assert _loss(fresh, data) < 0.85 * before


def _reach_joined(params, root, count, salt):
    """R's training samples on micro's train houses with the encoder's reach pairs appended, and their views."""
    from ptm.learn.train_rotation import rotation_set

    houses, samples = rotation_set(params, root, "train", count, salt)
    source = CachedViews([embedding_tables(params, root, houses)[name] for name in houses])
    return houses, samples, rotation_set(params, root, "train", count, salt, reach=True)[1], source


def test_the_encoder_s_reach_task_adds_a_lattice_pair_with_its_curve_label_to_each_r_sample(
    micro_learned, micro_trained
):
    root = micro_trained["root"]
    houses, samples, joined, _ = _reach_joined(micro_learned, root, 300, "reach-pairs")
    assert (joined.requests[:, :5] == samples.requests).all()  # R's sample as it was
    assert (joined.labels == samples.labels).all() and (joined.rounds == samples.rounds).all()
    bins = micro_learned.networks.heading_bins
    ends = joined.requests[:, 5:].reshape(len(joined), 2, 4, 3)  # two panoramas, four views each
    assert (ends[..., :2] == ends[:, :, :1, :2]).all()  # one house and node per panorama
    assert ((ends[..., 2] - ends[:, :, :1, 2]) % bins == network_view_indices(bins, 4)).all()  # its network views
    curve, truths = load_curve(micro_learned, root), load_truths(micro_learned, root, houses)
    expected = np.array(
        [
            curve(
                *truths[house].travel_distances(
                    truths[house].lattice.positions[[a]], truths[house].lattice.positions[[b]]
                )
            )[0]
            for house, a, b in zip(ends[:, 0, 0, 0], ends[:, 0, 0, 1], ends[:, 1, 0, 1])
        ]
    )
    assert joined.extra.shape == (300, 1) and np.allclose(joined.extra[:, 0], expected)
    assert joined.extra.min() < 0.2 < 0.8 < joined.extra.max()  # near and far pairs both


def test_r_with_a_reach_weight_adds_the_comparison_head_s_loss(micro_learned, micro_trained):
    _, samples, joined, source = _reach_joined(micro_learned, micro_trained["root"], 128, "reach-loss")
    networks = micro_learned.networks
    module = RotationModule(
        RotationSpec(networks.embedding, networks.hidden, networks.r_rounds, networks.heading_bins, reach=0.5)
    ).eval()
    batch = next(iter(SamplesDataModule(joined, source, 64).train_dataloader()))
    views = batch["views"]
    with torch.no_grad():
        total = module._step(batch, "val")
        rotation = torch.nn.functional.cross_entropy(module(views[:, :5], batch["round"]), batch["label"])
        reach = torch.nn.functional.binary_cross_entropy_with_logits(
            module.reach_head(views[:, 5:9], views[:, 9:])[:, 0], batch["extra"][:, 0]
        )
    assert float(total) == pytest.approx(float(rotation + 0.5 * reach), rel=1e-5)
    plain = next(iter(SamplesDataModule(samples, source, 64).train_dataloader()))
    with pytest.raises(ValueError, match=r"got 5 views and 0 extra values per sample, expected 5 \+ 2 x 4 views"):
        module._step(plain, "val")


def test_r_with_a_depth_weight_adds_the_depth_head_s_error_on_r_s_five_views(micro_learned, micro_trained):
    from ptm.learn.samples import view_depths
    from ptm.learn.train_rotation import rotation_set

    root = micro_trained["root"]
    networks = micro_learned.networks
    houses, both = rotation_set(micro_learned, root, "train", 128, "depth-loss", reach=True, depth=True)
    truths = load_truths(micro_learned, root, houses)
    bins = networks.encoder_depth_bins
    assert both.extra.shape == (128, 1 + 5 * bins)
    assert np.array_equal(
        both.extra[:, 1:],
        view_depths(
            truths,
            both.requests[:, :5],
            networks.heading_bins,
            micro_learned.camera.view_fov_deg,
            bins,
            networks.encoder_depth_max_m,
        ),
    )
    source = CachedViews([embedding_tables(micro_learned, root, houses)[name] for name in houses])
    module = RotationModule(
        RotationSpec(
            networks.embedding,
            networks.hidden,
            networks.r_rounds,
            networks.heading_bins,
            reach=0.5,
            depth=2.0,
            depth_bins=bins,
        )
    ).eval()
    batch = next(iter(SamplesDataModule(both, source, 64).train_dataloader()))
    views, extra = batch["views"], batch["extra"]
    with torch.no_grad():
        total = module._step(batch, "val")
        rotation = torch.nn.functional.cross_entropy(module(views[:, :5], batch["round"]), batch["label"])
        reach = torch.nn.functional.binary_cross_entropy_with_logits(
            module.reach_head(views[:, 5:9], views[:, 9:])[:, 0], extra[:, 0]
        )
        predicted = views[:, :5] @ module.depth_head.weight.T + module.depth_head.bias
        depth = ((predicted - extra[:, 1:].reshape(-1, 5, bins)) ** 2).mean()
    assert float(total) == pytest.approx(float(rotation + 0.5 * reach + 2.0 * depth), rel=1e-5)


def test_a_reach_weight_trains_the_encoder_on_both_tasks(micro_trained, tmp_path):
    params = load_params(REPO / "params.yaml", "micro", ["networks.encoder_reach_weight=1.0"])
    root = micro_trained["root"]
    data_dir = tmp_path / "data"
    data_dir.mkdir()
    for name in ("envs", "obs", "explore", "truth"):
        (data_dir / name).symlink_to(root / name)
    summary = train(params, data_dir, "encoder")
    assert {"train_reach_loss", "val_reach_loss"} <= set(summary)
    both = load_weights(weights_path(data_dir, "encoder"), "encoder", ViewEncoder).state_dict()
    rotation_only = load_weights(weights_path(root, "encoder"), "encoder", ViewEncoder).state_dict()
    assert set(both) == set(rotation_only)  # the comparison head is dropped: the same encoder shapes
    assert not all(torch.equal(both[key], rotation_only[key]) for key in both)


def test_actor_critic_beats_a_random_policy(micro_trained, tmp_path):
    # actor-critic alone on the comparison features: with the raw views too, 150 updates from scratch on micro
    # stayed below random actions (measured 0.34 against 0.40); after imitation, as the pipeline trains it, they help.
    # Without them, 150 updates sat on the margin (0.39 against 0.40 on one machine); 300 reach 0.85
    params = load_params(
        REPO / "params.yaml",
        "micro",
        [
            "training.c.imitation.rounds=0",
            "training.c.actor_critic.updates=300",
            "training.c.max_distance_m=2.0",
            "networks.c_raw_views=false",
        ],
    )
    root = micro_trained["root"]
    data_dir = _data_with_encoder(root, tmp_path)
    summary = train(params, data_dir, "c")  # actor-critic alone, no imitation
    assert "imitation" not in summary and summary["actor_critic"]["updates"] == 300
    names, houses = control_houses(params, root, "train")
    truths = load_truths(params, root, names)
    pairs = draw_pairs(params, houses, names, 80, 2.0, salt=99)
    trained = load_weights(weights_path(data_dir, "c"), "c", PairModule)
    tasks = PairTasks(params, houses, truths, pairs, 30, True)
    ours = run_pairs(tasks, trained, desc=None)
    chance = run_pairs(tasks, _RandomPolicy(trained), desc=None)
    assert ours["reached"].mean() > chance["reached"].mean() + 0.1, (ours["reached"].mean(), chance["reached"].mean())


class _RandomPolicy(torch.nn.Module):
    """Uniformly random actions, with the interface of a trained C."""

    def __init__(self, like: PairModule) -> None:
        super().__init__()
        self.hparams = like.hparams
        self._generator = torch.Generator().manual_seed(0)

    def forward(self, views, extra=None):
        return torch.rand(len(views), 4, generator=self._generator)


def test_l_labels_are_the_trained_controllers_own_rollouts(micro_learned, micro_trained):
    root = micro_trained["root"]
    labels = pd.read_parquet(model_dir(root, "l") / "l_labels.parquet")
    assert len(labels) >= micro_learned.training.l.label_pairs - 1
    assert 0 < labels["reached"].mean() < 1  # both outcomes occur
    again = label_reachability(micro_learned, root)
    assert again["reached"].tolist() == labels["reached"].tolist()  # the same C, pairs and noise: the same labels
    near, far = labels[labels["straight_m"] < 1.0], labels[labels["straight_m"] > 3.0]
    assert near["reached"].mean() > far["reached"].mean()


def test_l_trained_on_the_rollout_labels_alone_ranks_them(micro_learned, micro_trained, tmp_path):
    """Without the pretraining on the oracle curve, L fits C's own outcomes: it ranks the pairs C reached above
    those it did not (labels read back from the parquet file; inverted labels would rank them below)."""
    root = tmp_path / "data"
    shutil.copytree(micro_trained["root"], root)
    params = load_params(REPO / "params.yaml", "micro", ["training.l.pretrain_samples=0", "training.patience=0"])
    train(params, root, "l")
    labels = pd.read_parquet(model_dir(root, "l") / "l_labels.parquet")
    names = control_houses(params, root, "train")[0]  # the order the labels' house numbers index
    tables = embedding_tables(params, root, names)
    fitted = reachability_auc(
        load_weights(weights_path(root, "l"), "l", PairModule), labels, [tables[n] for n in names]
    )
    assert fitted["roc_auc"] >= 0.7, fitted


def test_the_trained_l_and_r_beat_chance_on_the_test_houses(micro_trained):
    # chance: an L that ignores its inputs has ROC AUC 0.5; a random rotation's median absolute error is 90 degrees
    root = micro_trained["root"]
    l_summary = read_json(model_dir(root, "l") / "summary.json")["test_houses"]
    assert min(entry["roc_auc"] for entry in l_summary.values()) >= 0.6
    r_summary = read_json(model_dir(root, "r") / "summary.json")["test_houses"]
    assert r_summary["median_error_deg"] <= 45.0


def test_far_pairs_join_frames_beyond_the_nearby_gap(micro_learned, micro_trained):
    names, houses = control_houses(micro_learned, micro_trained["root"], "train")
    gap = micro_learned.oracle.calibration_max_gap_steps
    near = draw_pairs(micro_learned, houses, names, 40, 6.0, salt=7)
    mixed = draw_pairs(micro_learned, houses, names, 40, 6.0, salt=7, far_fraction=0.5)

    def gaps(pairs):
        return np.array([abs(pair.target - pair.start) for pair in pairs])

    assert len(mixed) == len(near) == 40
    assert (gaps(near) <= gap).all() and (gaps(near) > 0).all()
    assert (gaps(mixed) > gap).sum() >= 5 and (gaps(mixed) > 0).all()


def test_pairs_out_of_the_budgets_reach_fail_without_stepping(micro_learned, micro_trained):
    root = micro_trained["root"]
    names, houses = control_houses(micro_learned, root, "train")
    pairs = draw_pairs(micro_learned, houses, names, 60, 6.0, salt=11)
    policy = load_weights(weights_path(root, "c"), "c", PairModule)
    tasks = PairTasks(micro_learned, houses, load_truths(micro_learned, root, names), pairs, 4, True)
    frame = run_pairs(tasks, policy, desc=None)
    motion = micro_learned.motion
    farthest = 4 * motion.forward_m + micro_learned.nav.success_radius_m + 3 * motion.actuation_sigma_xy_m * 2
    beyond, within = frame[frame["straight_m"] > farthest], frame[frame["straight_m"] <= farthest]
    assert len(beyond) and len(within)
    assert (beyond["steps"] == 0).all() and not beyond["reached"].any()
    assert (within[within["straight_m"] > micro_learned.nav.success_radius_m]["steps"] > 0).all()


def test_rollouts_draw_c_actions_reproducibly_or_take_the_argmax(micro_learned, micro_trained):
    root = micro_trained["root"]
    names, houses = control_houses(micro_learned, root, "train")
    truths = load_truths(micro_learned, root, names)
    pairs = draw_pairs(micro_learned, houses, names, 40, 2.0, salt=13)
    trained = load_weights(weights_path(root, "c"), "c", PairModule)
    torch.manual_seed(0)
    policy = type(trained).from_hparams(trained.hparams).eval()  # untrained: its softmax is spread, so draws differ
    greedy_params = updated(micro_learned, {"training.c.actions": "argmax"})
    assert micro_learned.training.c.actions == "sample"

    def steps(params) -> list[int]:
        return run_pairs(PairTasks(params, houses, truths, pairs, 12, True), policy, desc=None)["steps"].tolist()

    sampled = steps(micro_learned)
    assert steps(micro_learned) == sampled  # seeded: the same draws again
    assert steps(greedy_params) == steps(greedy_params) != sampled


def test_rollouts_shared_out_to_workers_give_the_rows_of_one_process(micro_learned, micro_trained):
    root = micro_trained["root"]
    names, houses = control_houses(micro_learned, root, "train")
    pairs = draw_pairs(micro_learned, houses, names, 30, 3.0, salt=17)
    setting = RolloutSetting(micro_learned, root, tuple(names))
    alone = run_pairs_in_workers(setting, pairs, 12, True, workers=1, desc=None, batch=4)
    shared = run_pairs_in_workers(setting, pairs, 12, True, workers=2, desc=None, batch=4, batches_per_share=2)
    assert len(pairs) > 4 * 2 * 2  # more shares than workers, each of several batches
    assert alone["steps"].sum() > 0 and 0 < alone["reached"].mean() < 1
    pd.testing.assert_frame_equal(shared, alone)


def test_l_pretraining_pairs_carry_the_oracle_curve(micro_learned, micro_trained):
    root = micro_trained["root"]
    truth = load_truths(micro_learned, root, split_houses(root, "train"))[0]
    curve = load_curve(micro_learned, root)
    samples = reach_curve_samples(truth, 0, 40, 16, 4, curve, 2.0, np.random.default_rng(2))
    nodes = truth.lattice.positions
    a, b = samples.requests[:, 0, 1], samples.requests[:, 4, 1]
    assert np.allclose(samples.labels, curve(*truth.travel_distances(nodes[a], nodes[b])))
    assert (np.hypot(*(nodes[a] - nodes[b]).T)[::2] <= 2.0).all()  # half the pairs nearby
    assert samples.labels.min() < 0.1 and samples.labels.max() > 0.9
    assert (samples.requests[3, 4:] == panorama_requests(0, b[3], samples.requests[3, 4, 2], 16, 4)).all()
    assert micro_trained["summaries"]["l"]["pretraining"]["samples"] == micro_learned.training.l.pretrain_samples


def test_l_labels_hold_for_any_target_heading():
    frame = pd.DataFrame(
        {
            "house": [0, 0],
            "node_start": [3, 5],
            "front_start": [1, 2],
            "node_target": [4, 6],
            "front_target": [0, 7],
            "reached": [True, False],
        }
    )
    samples = pair_samples(frame, 16, 4, target_headings=3, rng=np.random.default_rng(1))
    assert len(samples) == 8 and samples.labels.tolist() == [1.0, 0.0] * 4
    assert (samples.requests[:, :4] == np.tile(samples.requests[:2, :4], (4, 1, 1))).all()  # the start stays
    assert len({int(front) for front in samples.requests[::2, 4, 2]}) > 1  # the target turns


def test_l_is_relabelled_when_the_labelling_params_change(micro_learned, micro_trained, tmp_path):
    data_dir = _data_with_encoder(micro_trained["root"], tmp_path)
    (data_dir / "models" / "c").symlink_to(micro_trained["root"] / "models" / "c")
    labels = data_dir / "models" / "l" / "l_labels.parquet"
    train(micro_learned, data_dir, "l")
    first = pd.read_parquet(labels)
    fewer = load_params(REPO / "params.yaml", "micro", ["training.l.label_pairs=120"])
    train(fewer, data_dir, "l")
    assert len(pd.read_parquet(labels)) < len(first)


def test_a_cache_from_other_panoramas_is_refused_and_computed_again(micro_learned, micro_trained, tmp_path):
    root, house = micro_trained["root"], micro_trained["houses"][-1]
    data_dir = tmp_path / "data"
    (data_dir / "models").mkdir(parents=True)
    for name in ("envs", "explore", "truth"):
        (data_dir / name).symlink_to(root / name)
    (data_dir / "models" / "encoder").symlink_to(root / "models" / "encoder")
    shutil.copytree(root / "obs", data_dir / "obs", symlinks=True)
    shutil.copytree(root / "embeddings", data_dir / "embeddings")
    before = embedding_tables(micro_learned, data_dir, [house])[house].embeddings
    store_dir = data_dir / "obs" / house
    index = read_json(store_dir / INDEX)
    first = index["chunks"][0]
    panoramas = read_npz(store_dir / first["file"], ("panoramas",))["panoramas"]
    nodes = np.arange(first["start"], first["stop"], dtype=np.int64)
    first["sha256"] = write_npz_atomic(store_dir / first["file"], {"panoramas": 255 - panoramas, "nodes": nodes})
    write_json_atomic(store_dir / INDEX, index)
    with pytest.raises(ArtifactError, match=f"{house}.npz: computed from observation store"):
        embedding_tables(micro_learned, data_dir, [house])
    assert train(micro_learned, data_dir, "embeddings")["encoded"] == [house]
    after = embedding_tables(micro_learned, data_dir, [house])[house].embeddings
    assert not np.array_equal(after[first["start"]], before[first["start"]])
    assert np.array_equal(after[first["stop"] :], before[first["stop"] :])


def _data_with_encoder(root, tmp_path):
    """A data directory sharing micro's world, encoder and cache, with no other network trained."""
    data_dir = tmp_path / "data"
    (data_dir / "models").mkdir(parents=True)
    for name in ("envs", "obs", "explore", "truth", "embeddings"):
        (data_dir / name).symlink_to(root / name)
    (data_dir / "models" / "encoder").symlink_to(root / "models" / "encoder")
    return data_dir


def _rotation_fit_inputs(params, root, tmp_path, count, salt):
    """A data directory with micro's encoder, R's training pairs on the train houses and their cached views."""
    from ptm.learn.train_rotation import rotation_set

    houses = split_houses(root, "train")
    source = CachedViews([embedding_tables(params, root, houses)[name] for name in houses])
    return _data_with_encoder(root, tmp_path), rotation_set(params, root, "train", count, salt)[1], source


def test_checkpoints_resume_and_reload(micro_learned, micro_trained, tmp_path):
    data_dir, samples, source = _rotation_fit_inputs(micro_learned, micro_trained["root"], tmp_path, 256, "resume")
    crash = _CrashAfter(2)
    with pytest.raises(RuntimeError, match="killed"):
        fit(
            micro_learned,
            data_dir,
            "r",
            RotationModule(RotationSpec(32, 16, 2, 16)),
            SamplesDataModule(samples, source, 64),
            max_epochs=2,
            saving=Saving(every_n_train_steps=1),
            callbacks=[crash],
        )
    assert (model_dir(data_dir, "r") / "checkpoints" / "last.ckpt").is_file()
    counter = _CrashAfter(None)
    resumed = fit(
        micro_learned,
        data_dir,
        "r",
        RotationModule(RotationSpec(32, 16, 2, 16)),
        SamplesDataModule(samples, source, 64),
        max_epochs=2,
        saving=Saving(every_n_train_steps=1),
        callbacks=[counter],
    )
    assert resumed.global_step == 8 and counter.batches < 8  # went on from step 2: a fresh fit takes 8 batches
    assert not (model_dir(data_dir, "r") / "checkpoints").exists()  # a finished fit leaves nothing to resume


def test_a_fit_with_validation_stops_early_and_keeps_its_best_epoch(micro_learned, micro_trained, tmp_path):
    data_dir, samples, source = _rotation_fit_inputs(micro_learned, micro_trained["root"], tmp_path, 512, "early")
    opposite = type(samples)(samples.requests, samples.extra, (samples.labels + 2) % 4, samples.rounds)
    data = SamplesDataModule(samples, source, 64, opposite)  # learning the training set raises this validation loss
    module = RotationModule(RotationSpec(32, 16, 2, 16))
    trainer = fit(micro_learned, data_dir, "r", module, data, max_epochs=6)
    kept, best, last = (float(trainer.callback_metrics[key]) for key in ("kept_epoch", "kept_val_loss", "val_loss"))
    assert trainer.current_epoch == kept + micro_learned.training.patience < 6  # stopped early
    assert best < last
    again = trainer.validate(module, datamodule=data, verbose=False)[0]["val_loss"]
    assert again == pytest.approx(best, rel=1e-5)  # the module holds the best epoch's weights


class _PeakedValidation(pl.LightningModule):
    """Counts its updates in a buffer; its validation score peaks after `peak` updates (-|updates - peak|)."""

    def __init__(self, peak):
        super().__init__()
        self.peak = peak
        self.weight = torch.nn.Parameter(torch.zeros(1))
        self.register_buffer("updates", torch.zeros(()))

    def training_step(self, batch, batch_index):
        self.updates += 1
        return (self.weight - 1.0).pow(2).sum()

    def validation_step(self, batch, batch_index):
        self.log("val_score", -abs(float(self.updates) - self.peak))

    def train_dataloader(self):
        return torch.utils.data.DataLoader(range(60), batch_size=1)

    def val_dataloader(self):
        return torch.utils.data.DataLoader(range(1), batch_size=1)

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.01)


def test_a_fit_keeping_its_best_validation_holds_the_weights_of_that_update(micro_learned, tmp_path, monkeypatch):
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'mlflow.db'}")
    encoder = weights_path(tmp_path, "encoder")  # the training key names the encoder a network builds on
    encoder.parent.mkdir(parents=True)
    encoder.write_bytes(b"an encoder")
    module = _PeakedValidation(peak=30)
    trainer = fit(
        micro_learned,
        tmp_path,
        "c",
        module,
        saving=Saving(keep_best=("val_score", "max")),
        val_check_interval=10,
        num_sanity_val_steps=0,
    )
    assert trainer.global_step == 60  # trained to the end: no early stop
    # validations after 10, 20, ..., 60 updates score -20, -10, 0, -10, -20, -30: the third is kept
    assert float(module.updates) == 30.0
    assert float(trainer.callback_metrics["kept_step"]) == 30.0
    assert float(trainer.callback_metrics["kept_val_score"]) == 0.0
    assert float(trainer.callback_metrics["val_score"]) == -30.0  # the last validation, not the kept one


def test_actor_critic_keeps_the_update_that_drove_the_validation_house_best(micro_trained, tmp_path, monkeypatch):
    import mlflow

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    root = micro_trained["root"]
    data_dir = _data_with_encoder(root, tmp_path)
    overrides = [  # actor-critic alone, validated every 4 of 40 updates: a policy that moves between validations
        "training.c.imitation.rounds=0",
        "training.c.actor_critic.updates=40",
        "training.c.actor_critic.critic_warmup=2",
        "training.c.actor_critic.validation_every=4",
        "training.learning_rate=0.0003",  # at 0.001 its entropy is under 0.4 by update 5, every validation alike
    ]
    params = load_params(REPO / "params.yaml", "micro", overrides)
    summary = train(params, data_dir, "c")["actor_critic"]
    client = mlflow.MlflowClient(uri)
    (run,) = client.search_runs([client.get_experiment_by_name("ptm").experiment_id])
    history = sorted((point.step, point.value) for point in client.get_metric_history(run.info.run_id, "val_success"))
    # Lightning logs what it measures after update n at step n - 1 (as it logs update n's training loss)
    assert [step + 1 for step, _ in history] == list(range(4, 41, 4))
    values = [value for _, value in history]
    assert len(set(values)) > 1  # the validations tell updates apart, so keeping the best is a choice
    best = max(values)
    assert summary["kept_val_success"] == pytest.approx(best)
    assert summary["kept_step"] == next(step + 1 for step, value in history if value == best)  # the first of equals
    names, houses = control_houses(params, data_dir, "val", with_truths=True)
    tasks = validation_tasks(params, houses, names, with_hint=True)
    assert tasks is not None and len(tasks.pairs) == params.training.c.actor_critic.validation_pairs
    policy = load_weights(weights_path(data_dir, "c"), "c", PairModule)
    rows = run_pairs(tasks, policy, desc=None)
    for house in houses:
        house.scene.close()
    assert rows["reached"].mean() == pytest.approx(best)  # the shipped weights are the kept update's


def test_c_summary_names_the_validation_houses_of_each_stage_that_validates(micro_trained, tmp_path):
    root = micro_trained["root"]
    val_houses = read_json(root / "envs" / "index.json")["splits"]["val"]
    assert val_houses
    pipeline = read_json(root / "models" / "c" / "summary.json")  # micro validates both stages
    assert pipeline["imitation"]["validation_houses"] == val_houses
    assert pipeline["actor_critic"]["validation"]["houses"] == val_houses
    overrides = [
        "training.c.imitation.rounds=1",
        "training.c.imitation.validation_steps=0",
        "training.c.actor_critic.updates=4",
    ]
    params = load_params(REPO / "params.yaml", "micro", overrides + ["training.c.actor_critic.validation_every=2"])
    summary = train(params, _data_with_encoder(root, tmp_path), "c")
    assert summary["imitation"]["validation_houses"] == []  # imitation drove no validation house
    assert summary["actor_critic"]["validation"]["houses"] == val_houses


class _CrashAfter(pl.Callback):
    """Counts training batches; raises after `steps` of them (a killed stage)."""

    def __init__(self, steps):
        self.steps, self.batches = steps, 0

    def on_train_batch_end(self, trainer, *args):
        self.batches += 1
        if self.steps is not None and trainer.global_step >= self.steps:
            raise RuntimeError("killed")


@pytest.mark.parametrize("network", ["c", "l", "r", "sptm_locomotion"])
def test_the_same_seed_gives_the_same_weights(micro_learned, micro_trained, tmp_path, network):
    root = micro_trained["root"]
    data_dir = _data_with_encoder(root, tmp_path)
    if network == "l":
        for name in ("calibration", "models/c"):
            (data_dir / name).symlink_to(root / name)
    torch.seed()
    train(micro_learned, data_dir, network)
    module = RotationModule if network == "r" else PairModule
    again = load_weights(weights_path(data_dir, network), network, module).state_dict()
    reference = load_weights(weights_path(root, network), network, module).state_dict()
    assert all(torch.equal(again[key], reference[key]) for key in reference)


def test_l_comes_out_the_same_whether_its_labels_are_rolled_out_or_read_back(micro_learned, micro_trained, tmp_path):
    root = micro_trained["root"]  # its L labelled in the same process (building C draws initial weights)
    data_dir = _data_with_encoder(root, tmp_path)
    for name in ("calibration", "models/c"):
        (data_dir / name).symlink_to(root / name)
    (data_dir / "models" / "l").mkdir()
    for name in ("l_labels.parquet", "labels.json"):
        shutil.copy(root / "models" / "l" / name, data_dir / "models" / "l" / name)
    torch.seed()
    train(micro_learned, data_dir, "l")
    again = load_weights(weights_path(data_dir, "l"), "l", PairModule).state_dict()
    reference = load_weights(weights_path(root, "l"), "l", PairModule).state_dict()
    assert all(torch.equal(again[key], reference[key]) for key in reference)


def test_bad_checkpoints_are_one_line_errors_naming_the_file(micro_trained, tmp_path):
    root = micro_trained["root"]
    with pytest.raises(ArtifactError, match=r"missing\.pt: no such checkpoint"):
        load_weights(tmp_path / "missing.pt", "l", PairModule)
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(weights_path(root, "l").read_bytes()[:500])
    with pytest.raises(ArtifactError, match=r"truncated\.pt: not a readable checkpoint") as caught:
        load_weights(truncated, "l", PairModule)
    assert "\n" not in str(caught.value)
    with pytest.raises(ArtifactError, match=r"weights\.pt: holds network 'l', expected 'r'"):
        load_weights(weights_path(root, "l"), "r", RotationModule)


def test_the_control_task_is_a_registered_gymnasium_env(micro_trained):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(
        ENV_ID, params_path=str(REPO / "params.yaml"), data_dir=str(micro_trained["root"]), profile="micro", seed=3
    )
    check_env(env.unwrapped, skip_render_check=True)
    observation, info = env.reset(seed=4)
    assert observation.shape == env.observation_space.shape and info["distance_m"] > 0
    total, steps = 0.0, 0
    for _ in range(40):
        observation, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        total, steps = total + reward, steps + 1
        if terminated or truncated:
            break
    assert steps <= 30  # the task's budget (training.c.budget_steps)
    assert isinstance(env.unwrapped, LocalControlEnv)


def _first_hints(root: Path, overrides: list[str], tasks: int = 200) -> np.ndarray:
    """The hint (as a point in the agent's frame) at the start of actor-critic's first `tasks` tasks."""
    from ptm.config import load_params
    from ptm.learn.control_env import open_control_houses

    params = load_params(REPO / "params.yaml", "micro", overrides)
    names = split_houses(root, "train")
    env = LocalControlEnv(params, open_control_houses(params, root, names, embedding_tables(params, root, names)))
    hints = np.array([env.reset(seed=task)[0][-3:] for task in range(tasks)])  # cos, sin of the bearing, distance
    return hints[:, :2] * hints[:, 2:]


def test_c_s_training_tasks_misplace_the_hint_as_much_as_asked(micro_trained):
    root = micro_trained["root"]
    plain = _first_hints(root, [])
    turned = _first_hints(root, ["training.c.actor_critic.hint_noise_deg=30"])
    moved = _first_hints(root, ["training.c.actor_critic.hint_offset_m=0.3"])
    assert np.allclose(np.hypot(*turned.T), np.hypot(*plain.T), atol=1e-5)  # the same tasks, turned only
    turns = np.degrees(np.angle((turned[:, 0] + 1j * turned[:, 1]) / (plain[:, 0] + 1j * plain[:, 1])))
    assert 22.0 < turns.std() < 38.0 and abs(np.median(turns)) < 6.0
    shifts = moved - plain  # the same tasks, measured from a point off the agent
    assert (0.24 < shifts.std(axis=0)).all() and (shifts.std(axis=0) < 0.36).all()
    assert np.abs(np.median(shifts, axis=0)).max() < 0.06


def test_learned_components_run_an_evaluation_and_say_so(micro_learned, micro_trained):
    table = evaluate(
        load_experiment(REPO / "experiments" / "table4.yaml"),
        micro_learned,
        micro_trained["root"],
        load_paper(REPO / "reports" / "paper.yaml"),
    ).table
    assert (table["components"] == "learned C, L, R (frozen encoder)").all()
    assert (
        table["accuracy_pct"].between(0, 100).all()
        and (table["queries"] == micro_learned.nav.localization.samples).all()
    )


def test_bench_localize_runs_the_trained_l_both_ways(micro_trained, capsys):
    import json

    from ptm.cli import main

    assert (
        main(
            [
                "bench",
                "localize",
                "--params",
                str(REPO / "params.yaml"),
                "--profile",
                "micro",
                "--json",
                "--data",
                str(micro_trained["root"]),
                "--vertices",
                "60",
            ]
        )
        == 0
    )
    result = json.loads(capsys.readouterr().out)
    assert result["network"].endswith("models/l/weights.pt")
    assert result["max_abs_difference"] < 1e-4 and result["speedup"] > 1


def test_end_to_end_training_trains_the_heads_through_their_own_encoder(micro_trained, tmp_path):
    from ptm.config import load_params

    params = load_params(
        REPO / "params.yaml",
        "micro",
        ["training.encoder=end_to_end", "training.head_samples=256", "training.head_epochs=1"],
    )
    data_dir = _data_with_encoder(micro_trained["root"], tmp_path)
    summary = train(params, data_dir, "r")
    assert summary["pixels"] is True and "test_houses" not in summary
    module = load_weights(weights_path(data_dir, "r"), "r", RotationModule)
    encoder = load_weights(weights_path(data_dir, "encoder"), "encoder", ViewEncoder)
    assert module.encoder is not None
    trained, shared = module.encoder.convs[0].weight, encoder.convs[0].weight
    fresh = ViewEncoder(params.networks.embedding, params.networks.encoder_width).convs[0].weight
    assert not torch.equal(trained, shared)  # trained further ...
    assert (trained - shared).abs().mean() < 0.2 * (fresh - shared).abs().mean()  # ... from the shared encoder


def test_paper_sizes_build_and_take_one_step():
    from ptm.config import load_params
    from ptm.learn.train_rotation import rotation_module

    params = load_params(REPO / "params.yaml", "paper")
    networks, camera = params.networks, params.camera
    assert (networks.embedding, camera.view_size) == (1024, 128)  # (paper)
    torch.manual_seed(0)
    modules = {
        "r": rotation_module(params, end_to_end=True),
        "c": PairModule(
            PairSpec(
                "c",
                4,
                networks.embedding,
                networks.hidden,
                4,
                pose=True,
                encoder_width=networks.encoder_width,
                end_to_end=True,
            )
        ),
    }
    pixels = {
        "r": torch.randint(0, 256, (2, 5, 3, 128, 128), dtype=torch.uint8),
        "c": torch.randint(0, 256, (2, 8, 3, 128, 128), dtype=torch.uint8),
    }
    batches = {
        "r": {
            "views": pixels["r"],
            "label": torch.tensor([0, 3]),
            "round": torch.tensor([0, 2]),
            "extra": torch.zeros(2, 0),
        },
        "c": {
            "views": pixels["c"],
            "label": torch.tensor([1, 2]),
            "round": torch.zeros(2, dtype=torch.long),
            "extra": torch.randn(2, 3),
        },
    }
    for name, module in modules.items():
        optimiser = torch.optim.SGD(module.parameters(), lr=0.01)
        before = module.encoder.convs[0].weight.detach().clone()
        module._step(batches[name], "train").backward()
        optimiser.step()
        assert not torch.equal(before, module.encoder.convs[0].weight), name


def test_the_trained_rs_cross_check_can_fail_within_a_sector_but_not_over_half_turns(micro_learned, micro_trained):
    from ptm.experiments.localization import cross_check_angles, rotated

    root, house = micro_trained["root"], micro_trained["houses"][-1]
    table = embedding_tables(micro_learned, root, [house])[house]
    rotation = LearnedRotation(load_weights(weights_path(root, "r"), "r", RotationModule))
    observer, nodes = EmbeddingObserver(table), table.lattice.positions
    rng = np.random.default_rng(4)
    pairs = [
        (
            observer.observe(Pose(*nodes[a], rng.uniform(-math.pi, math.pi))),
            observer.observe(Pose(*nodes[b], rng.uniform(-math.pi, math.pi))),
        )
        for a, b in rng.integers(len(nodes), size=(40, 2))
    ]

    def spread(angles):
        """Per pair, how far R's roll-corrected estimates fall apart (radians)."""
        estimates = [
            [
                wrap_angle(estimate + angle)
                for estimate in rotation.rotations([(rotated(q, angle), v) for q, v in pairs])
            ]
            for angle in angles
        ]
        return [
            max(abs(wrap_angle(other[index] - estimates[0][index])) for other in estimates[1:])
            for index in range(len(pairs))
        ]

    assert max(spread([0.0, math.pi])) < 1e-9  # half turns: the same first-round views, the check is vacuous
    assert max(spread(cross_check_angles(2))) > math.radians(micro_learned.nav.localization.cross_check_tolerance_deg)
    assert cross_check_angles(4)[:2] == pytest.approx([0.0, math.pi / 8])


def test_the_ablation_hands_networks_to_their_oracles_and_all_three_give_the_oracle_row(
    micro, micro_learned, micro_trained
):
    paper = load_paper(REPO / "reports" / "paper.yaml")
    ablation = load_experiment(REPO / "experiments" / "ablation.yaml")
    names = ("ptm", "ptm_oracle_l", "ptm_oracle_clr", "sptm_oracle_l", "sptm_oracle_cl")
    spec = ablation.model_copy(update={"methods": [ablation.method(name) for name in names]})
    table = evaluate(spec, micro_learned, micro_trained["root"], paper).table.set_index("method")
    assert table.loc["ptm", "components"] == "learned C, L, R (frozen encoder)"
    assert table.loc["ptm_oracle_l", "components"] == "learned C, R (frozen encoder); oracle L"
    assert table.loc["ptm_oracle_clr", "components"] == "oracle C, L, R"
    assert (table["length"] == max(micro_learned.explore.lengths)).all()
    table1 = load_experiment(REPO / "experiments" / "table1.yaml")
    assert table.loc["sptm_oracle_l", "components"] == "learned C, R (frozen encoder); oracle L"
    methods = [table1.method("ptm_sparsify_09"), table1.method("sptm")]
    oracle_spec = table1.model_copy(update={"methods": methods, "lengths": "longest"})
    oracle_rows = evaluate(oracle_spec, micro, micro_trained["root"], paper).table.set_index("method")
    for column in ("success_pct", "path_length_m", "steps", "vertices"):
        assert table.loc["ptm_oracle_clr", column] == pytest.approx(oracle_rows.loc["ptm_sparsify_09", column]), column
        assert table.loc["sptm_oracle_cl", column] == pytest.approx(oracle_rows.loc["sptm", column]), column


def test_a_house_with_l_handed_to_the_oracle_takes_its_thresholds_and_keeps_its_own_scores(
    micro_learned, micro_trained
):
    from ptm.experiments.context import HouseContext
    from ptm.models.learned import LearnedReachability, LearnedRotation
    from ptm.models.oracles import OracleReachability

    name = split_houses(micro_trained["root"], "test")[0]
    context = HouseContext.open(micro_learned, micro_trained["root"], name, with_pixels=False)
    try:
        handed = context.with_oracles(["l"])
        assert context.with_oracles([]) is context and context.with_oracles(["l"]) is handed
        assert isinstance(handed.reach(), OracleReachability) and isinstance(context.reach(), LearnedReachability)
        assert isinstance(handed.rotation(), LearnedRotation)
        radius = micro_learned.thresholds.oracle.reach_m
        assert handed.thresholds.reach == pytest.approx(handed.curves[0].at(radius))
        assert context.thresholds == micro_learned.thresholds.learned
        steps = context.steps(0, 20)
        assert handed.steps(0, 20) is steps
        assert handed.pair_tables(steps) is not context.pair_tables(steps)
    finally:
        context.close()


def test_an_oracle_l_beside_the_learned_c_follows_that_c_s_own_rollouts(micro_learned, micro_trained):
    """Handed L alone, the oracle L's curve is the one fitted to the learned C's rollouts (L's labels): over those
    pairs, near and far, it predicts the success rate counted in them; handed C too, or with
    `oracle.l_follows: local_oracle_c`, it stays the local oracle C's."""
    import pandas as pd

    from ptm.experiments.context import HouseContext
    from ptm.learn.store import model_dir

    root = micro_trained["root"]
    rollouts = pd.read_parquet(model_dir(root, "l") / "l_labels.parquet")
    name = split_houses(root, "test")[0]
    kept = micro_learned.model_copy(
        update={"oracle": micro_learned.oracle.model_copy(update={"l_follows": "local_oracle_c"})}
    )
    context = HouseContext.open(micro_learned, root, name, with_pixels=False)
    unchanged = HouseContext.open(kept, root, name, with_pixels=False)
    try:
        own, local = context.with_oracles(["l"]).curves, context.curves
        assert context.with_oracles(["c", "l"]).curves == local and unchanged.with_oracles(["l"]).curves == local
        assert own[1] == local[1] and own[0] != local[0]
        assert context.with_oracles(["c", "l"], l_of_learned_c=True).curves == own
        assert unchanged.with_oracles(["c", "l"], l_of_learned_c=True).curves == own
        predicted = own[0](rollouts["geodesic_m"].to_numpy(), rollouts["straight_m"].to_numpy())
        near = (rollouts["geodesic_m"] <= rollouts["geodesic_m"].median()).to_numpy()
        for part in (near, ~near):
            assert predicted[part].mean() == pytest.approx(rollouts["reached"].to_numpy()[part].mean(), abs=0.05)
        radius = micro_learned.thresholds.oracle.reach_m
        assert context.with_oracles(["l"]).thresholds.reach == pytest.approx(own[0].at(radius))
    finally:
        context.close()
        unchanged.close()


@pytest.mark.parametrize("follows", ["driving_c", "local_oracle_c"])
def test_ablation_methods_that_differ_only_in_c_share_the_map_their_own_l_and_r_build(
    follows, micro_learned, micro_trained
):
    """...unless their oracle L follows the C that drives: then handing C beside L changes L, and the map."""
    from ptm.experiments.context import HouseContext
    from ptm.experiments.methods import component_maps, method_maps

    params = micro_learned.model_copy(update={"oracle": micro_learned.oracle.model_copy(update={"l_follows": follows})})
    ablation = load_experiment(REPO / "experiments" / "ablation.yaml")
    names = ("ptm", "ptm_oracle_c", "ptm_oracle_l", "ptm_oracle_cl", "ptm_oracle_lr", "ptm_oracle_clr_learned_l")
    methods = [ablation.method(name) for name in names]
    length = max(params.explore.lengths)
    context = HouseContext.open(
        params, micro_trained["root"], split_houses(micro_trained["root"], "test")[0], with_pixels=False
    )
    follows_c = follows == "driving_c"

    def edges(topo):
        return sorted((u, v, data["kind"], round(data["score"], 12)) for u, v, data in topo.graph.edges(data=True))

    try:
        steps = context.steps(0)
        maps = method_maps(context, steps, methods, [length])
        assert maps[("ptm_oracle_c", length)] is maps[("ptm", length)]
        assert (maps[("ptm_oracle_cl", length)] is maps[("ptm_oracle_l", length)]) is not follows_c
        assert (maps[("ptm_oracle_clr_learned_l", length)] is maps[("ptm_oracle_lr", length)]) is follows_c
        for method, shared in (("ptm_oracle_c", "ptm"), ("ptm_oracle_cl", "ptm_oracle_l")):
            handed = ablation.method(method)  # built apart, on the context that also hands C over
            alone = component_maps(context.with_oracles(handed.oracles), steps, [handed], [length])[(method, length)]
            assert edges(alone) == edges(maps[(method, length)])
            same = method == "ptm_oracle_c" or not follows_c
            assert (edges(alone) == edges(maps[(shared, length)])) is same
            if same:
                assert sorted(alone.vertices) == sorted(maps[(shared, length)].vertices)
        learned, oracle = (maps[(name, length)] for name in ("ptm", "ptm_oracle_l"))
        assert sorted(learned.graph.edges) != sorted(oracle.graph.edges)  # a handed L builds another map
    finally:
        context.close()


def test_l_ceiling_reruns_the_pairs_l_was_scored_on(micro_learned, micro_trained, capsys):
    """Run 0 of `ptm diagnose l-ceiling` is the rollout `ptm train l` scored L on (the same AUC); a greedy C
    without motion noise never disagrees with itself, so its runs predict each other perfectly."""
    root = micro_trained["root"]
    micro_args = ["--params", str(REPO / "params.yaml"), "--profile", "micro", "--data", str(root), "--quiet"]
    assert main(["diagnose", "l-ceiling", "--repeats", "2", "--json", *micro_args]) == 0
    result = json.loads(capsys.readouterr().out)
    scored = micro_trained["summaries"]["l"]["test_houses"]
    for name in ("as_labelled", "near_pairs_only"):
        assert 0.0 < result[name]["positive_fraction"] < 1.0
        assert result[name]["l_auc_per_run"][0] == pytest.approx(scored[name]["roc_auc"])
        assert result[name]["pairs"] == scored[name]["pairs"]
        assert (result[name]["mixed_outcome_fraction"] > 0) == (result[name]["leave_one_out_auc"] < 1)  # 2 runs
    still = load_params(
        REPO / "params.yaml",
        "micro",
        [
            "training.c.actions=argmax",
            *(
                f"motion.{key}=0"
                for key in (
                    "actuation_sigma_xy_m",
                    "actuation_sigma_theta_deg",
                    "odometry_sigma_xy_m",
                    "odometry_sigma_theta_deg",
                )
            ),
        ],
    )
    steady = outcome_ceiling(still, root, repeats=3)
    for name in ("as_labelled", "near_pairs_only"):
        assert 0.0 < steady[name]["positive_fraction"] < 1.0
        assert steady[name]["mixed_outcome_fraction"] == 0.0
        assert steady[name]["leave_one_out_auc"] == 1.0
    assert main(["diagnose", "l-ceiling", "--repeats", "1", *micro_args]) == 2
    assert "repeats 1: expected at least 2" in capsys.readouterr().err


def test_both_aligned_rolls_recover_a_turn_at_one_node_exactly(micro_learned, micro_trained):
    root, house = micro_trained["root"], micro_trained["houses"][-1]
    table = embedding_tables(micro_learned, root, [house])[house]
    store = ObservationStore.open(root / "obs" / house)
    bins, width = table.bins, store.index["pano_shape"][1]
    x, y = table.lattice.positions[len(table.lattice) // 2]
    for first_bin, turn_bins in ((0, 5), (3, bins - 7), (bins - 2, bins // 2)):
        first, second = (Pose(x, y, 2 * math.pi * step / bins) for step in (first_bin, first_bin + turn_bins))
        a, b = (Observation(None, pose, table.row(pose.x, pose.y, pose.theta)) for pose in (first, second))
        assert aligned_rotation(a, b) == pytest.approx(2 * math.pi * turn_bins / bins)
    for turn_columns in (9, width - 31):
        first, second = Pose(x, y, 0.4), Pose(x, y, 0.4 + 2 * math.pi * turn_columns / width)
        a, b = (Observation(store.observe(pose.x, pose.y, pose.theta), pose) for pose in (first, second))
        assert pixel_aligned_rotation(a, b) == pytest.approx(2 * math.pi * turn_columns / width)


def test_r_alignment_scores_r_on_the_pairs_its_summary_was_measured_on(micro_learned, micro_trained, capsys, tmp_path):
    """`ptm diagnose r-alignment`'s R on the test houses is R's summary (the same pairs); both aligned rolls
    are scored on them, on training and test houses, and `--plot` draws them."""
    root = micro_trained["root"]
    micro_args = ["--params", str(REPO / "params.yaml"), "--profile", "micro", "--data", str(root), "--quiet"]
    plot = tmp_path / "figures" / "r-alignment.png"
    assert main(["diagnose", "r-alignment", "--json", "--plot", str(plot), *micro_args]) == 0
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    result = json.loads(capsys.readouterr().out)
    scored = micro_trained["summaries"]["r"]["test_houses"]
    assert result["test"]["r"]["median_error_deg"] == pytest.approx(scored["median_error_deg"])
    for split in ("train", "test"):
        for estimate in ("r", "aligned_embeddings", "aligned_pixels"):
            entry = result[split][estimate]
            assert 0.0 <= entry["median_error_deg"] <= 180.0 and 0.0 <= entry["within_10_deg"] <= 1.0
            assert set(entry["by_distance"]) == {"0 m", "(0, 0.3] m", "(0.3, 0.6] m", "(0.6, 1] m"}


def test_an_unreadable_last_checkpoint_is_discarded_with_a_warning_and_training_starts_over(
    micro_learned, tmp_path, caplog
):
    from ptm.learn.fitting import resumable_checkpoint

    networks = micro_learned.networks
    module = RotationModule(RotationSpec(networks.embedding, networks.hidden, networks.r_rounds, networks.heading_bins))
    assert resumable_checkpoint(micro_learned, tmp_path, "encoder", module) is None  # nothing to resume
    last = model_dir(tmp_path, "encoder") / "checkpoints" / "last.ckpt"
    torch.save({"state_dict": module.state_dict()}, last)
    assert resumable_checkpoint(micro_learned, tmp_path, "encoder", module) == last  # a readable one is resumed
    last.write_bytes(last.read_bytes()[:300])  # killed while writing
    with caplog.at_level("WARNING"):
        assert resumable_checkpoint(micro_learned, tmp_path, "encoder", module) is None
    assert "last.ckpt: unreadable checkpoint" in caplog.text and "trains from the start" in caplog.text
    assert not last.exists()
