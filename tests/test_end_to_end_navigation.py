"""L and R trained end to end (`training.encoder: end_to_end`, the `paper` profile's setting) cache their own
views and navigate on them: the rows navigation reads are checked against the modules run on those caches, and
an evaluation runs on them."""

import shutil

import numpy as np
import pandas as pd
import pytest
import torch

from ptm.config import load_params
from tests.conftest import REPO, observe_in_test_house


@pytest.fixture(scope="module")
def end_to_end(micro_trained, tmp_path_factory):
    """A copy of the micro data with L and R trained again through encoders of their own."""
    from ptm.learn.train import train
    from ptm.tracking.runs import tracking_at

    root = tmp_path_factory.mktemp("end_to_end") / "data"
    shutil.copytree(micro_trained["root"], root)
    params = load_params(
        REPO / "params.yaml",
        "micro",
        ["training.encoder=end_to_end", "training.head_samples=256", "training.head_epochs=1"],
    )
    uri = f"sqlite:///{tmp_path_factory.mktemp('mlflow') / 'mlflow.db'}"  # not the session's registry
    with tracking_at(uri):
        summaries = {network: train(params, root, network) for network in ("l", "r")}
    return {"root": root, "params": params, "summaries": summaries}


def test_l_and_r_cache_the_houses_navigation_reads_and_l_is_calibrated_on_its_own_views(end_to_end):
    from ptm.io import read_json
    from ptm.learn.modules import PairModule
    from ptm.learn.store import calibration_path, load_weights, model_dir, own_embedding_path, weights_path
    from ptm.sim.house import split_houses

    root = end_to_end["root"]
    navigated = split_houses(root, "val") + split_houses(root, "test") + split_houses(root, "mesh")
    for network in ("l", "r"):
        assert all(own_embedding_path(root, network, name).is_file() for name in navigated), network
        assert not any(own_embedding_path(root, network, name).exists() for name in split_houses(root, "train"))
    summary = read_json(model_dir(root, "l") / "summary.json")
    assert summary["calibration"] == read_json(calibration_path(root))  # written after the cache, into the summary
    assert summary["calibration"]["houses"] == split_houses(root, "val")
    assert set(summary["test_houses"]) == {"as_labelled", "near_pairs_only"}
    # the calibration's raw Brier score, again by hand: L's module on its own cache's rows of each rollout's pair
    params = end_to_end["params"]
    module = load_weights(weights_path(root, "l"), "l", PairModule).eval()
    bins, directions = params.networks.heading_bins, params.networks.l_directions
    indices = [(-i * (bins // directions)) % bins for i in range(directions)]
    tables = {index: np.load(own_embedding_path(root, "l", name))["embeddings"] for index, name in enumerate(navigated)}
    rollouts = pd.read_parquet(calibration_path(root).with_name("calibration_rollouts.parquet"))
    views = np.stack(
        [
            np.concatenate(
                [
                    np.roll(tables[row.house][row.node_start], -row.front_start, axis=0)[indices],
                    np.roll(tables[row.house][row.node_target], -row.front_target, axis=0)[indices],
                ]
            )
            for row in rollouts.itertuples()
        ]
    ).astype(np.float32)
    with torch.no_grad():
        probabilities = torch.sigmoid(module._head_logits(torch.from_numpy(views), None)[:, 0]).double().numpy()
    brier = float(np.mean((probabilities - rollouts["reached"].to_numpy()) ** 2))
    assert summary["calibration"]["brier_raw"] == pytest.approx(brier, abs=1e-4)


def test_navigation_reads_l_and_r_from_their_own_caches(end_to_end):
    from ptm.learn.modules import PairModule
    from ptm.learn.store import load_weights, weights_path
    from ptm.models.learned import LearnedRotation
    from ptm.models.trained import TrainedHead

    root, params = end_to_end["root"], end_to_end["params"]
    (query, target), (reach, rotation) = observe_in_test_house(
        params, root, [(2, 0.4), (6, 2.5)], lambda context: (context.reach(), context.rotation())
    )
    assert {"l", "r"} <= set(query.own_embeddings)
    module = load_weights(weights_path(root, "l"), "l", PairModule).eval()
    bins, directions = params.networks.heading_bins, params.networks.l_directions
    indices = [(-i * (bins // directions)) % bins for i in range(directions)]  # from the heading, clockwise
    rows = torch.from_numpy(
        np.concatenate([query.own_embeddings["l"][indices], target.own_embeddings["l"][indices]]).astype(np.float32)
    )[None]
    with torch.no_grad():  # L's module on its own cache's directions of the two panoramas
        expected = float(module._head_logits(rows, None)[0, 0])
    assert reach.logits(query, [target])[0] == pytest.approx(expected, abs=1e-3)
    assert isinstance(rotation, LearnedRotation)
    r = rotation.module
    frozen = LearnedRotation(TrainedHead("r", {**r.hparams, "end_to_end": False}, r.head))
    as_shared = [
        type(obs)(None, obs.true_pose, obs.own_embeddings["r"]) for obs in (query, target)
    ]  # R's own rows where a frozen R reads its rows
    assert rotation.rotations([(query, target), (target, query)]) == frozen.rotations(
        [(as_shared[0], as_shared[1]), (as_shared[1], as_shared[0])]
    )
    assert not np.allclose(query.own_embeddings["r"], query.embedding, atol=1e-2)  # other rows than the shared


def test_an_evaluation_runs_on_l_and_r_trained_end_to_end(end_to_end):
    from ptm.experiments.paper import load_paper
    from ptm.experiments.registry import evaluate
    from ptm.experiments.spec import load_experiment

    params = end_to_end["params"]
    table = evaluate(
        load_experiment(REPO / "experiments" / "table4.yaml"),
        params,
        end_to_end["root"],
        load_paper(REPO / "reports" / "paper.yaml"),
    ).table
    assert (table["components"] == "learned C, L, R (end_to_end encoder)").all()
    assert (table["queries"] == params.nav.localization.samples).all() and table["accuracy_pct"].between(0, 100).all()
