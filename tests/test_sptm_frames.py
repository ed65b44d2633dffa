"""What SPTM's networks learn from: every exploration sequence and expert trajectory of a house, by hand."""

import numpy as np
import pandas as pd
import pytest

from ptm.learn.train_sptm import run_shares, training_runs


def _house(tmp_path):
    house = tmp_path / "explore" / "train_0"
    house.mkdir(parents=True)
    sequences = pd.DataFrame({"sequence": [0, 0, 0, 1, 1, 1, 1, 1], "t": [0, 1, 2, 0, 1, 2, 3, 4]})
    pd.concat([sequences.iloc[3:], sequences.iloc[:3]]).assign(x=0.5).to_parquet(house / "exploration.parquet")
    pd.DataFrame({"trajectory": [0, 0, 1], "t": [0, 1, 0], "x": 1.5}).to_parquet(house / "trajectories.parquet")
    return tmp_path / "explore"


def test_every_run_is_each_sequence_then_each_trajectory_in_time_order(tmp_path):
    runs = training_runs(_house(tmp_path), "train_0", "every_run")
    assert [len(rows) for rows in runs] == [3, 5, 2, 1]  # sequences 0 and 1, then trajectories 0 and 1
    assert [rows["t"].tolist() for rows in runs[:2]] == [[0, 1, 2], [0, 1, 2, 3, 4]]
    assert [rows["x"].iloc[0] for rows in runs] == [0.5, 0.5, 1.5, 1.5]
    first = training_runs(tmp_path / "explore", "train_0", "first_sequence")
    assert [rows["t"].tolist() for rows in first] == [[0, 1, 2]]


def test_a_run_s_share_of_samples_is_its_share_of_frames_a_sample_can_start_from(tmp_path):
    runs = training_runs(_house(tmp_path), "train_0", "every_run")
    # starts: 2, 4, 1 and 0 (a one-frame trajectory has no frame after it), of 7
    assert run_shares(runs) == pytest.approx(np.array([2, 4, 1, 0]) / 7)
    assert run_shares(runs, 3) == pytest.approx(np.array([2, 4, 0, 0]) / 6)  # runs of 3 frames or more
    assert run_shares(runs, 4) == pytest.approx(np.array([0, 1, 0, 0]))


def test_retrieval_pairs_stay_half_positive_as_they_come_from_runs_long_enough_for_negatives(
    micro_world, micro_learned, tmp_path
):
    from ptm.data.truth import load_truths
    from ptm.learn.train_sptm import retrieval_and_locomotion_samples
    from ptm.sim.house import split_houses

    root = micro_world["root"]
    names = split_houses(root, "train")
    truths = load_truths(micro_learned, root, names)
    retrieval = retrieval_and_locomotion_samples(
        micro_learned, root, names, truths, "sptm_retrieval", np.random.default_rng(0)
    )
    # micro's trajectories (at most 150 steps) are shorter than twice the 100-step negative gap: every pair
    # comes from the 300-step exploration sequence, half of them positive, and none is lost
    assert len(retrieval) == micro_learned.training.head_samples
    assert retrieval.labels.mean() == pytest.approx(0.5, abs=0.01)
    moves = retrieval_and_locomotion_samples(
        micro_learned, root, names, truths, "sptm_locomotion", np.random.default_rng(0)
    )
    assert len(moves) == micro_learned.training.head_samples


def test_sptm_s_networks_stop_on_the_validation_houses_and_retrieval_reads_siamese_features(
    micro_trained, micro_learned
):
    from ptm.learn.store import weights_path
    from ptm.models.trained import read_checkpoint

    root = micro_trained["root"]
    for network in ("sptm_retrieval", "sptm_locomotion"):
        summary = micro_trained["summaries"][network]
        assert {"kept_epoch", "kept_val_loss", "val_loss"} <= set(summary), network  # a validation set was fitted on
        assert summary["kept_epoch"] in (1.0, 2.0)  # one of micro's two head epochs, counted from 1
    retrieval = read_checkpoint(weights_path(root, "sptm_retrieval"), "sptm_retrieval")
    locomotion = read_checkpoint(weights_path(root, "sptm_locomotion"), "sptm_locomotion")
    assert retrieval["hparams"]["siamese"] and not locomotion["hparams"]["siamese"]
    first = retrieval["state_dict"]["head.first.weight"]
    assert first.shape[1] == 4 * micro_learned.networks.embedding  # [a; b; a * b; |a - b|] of one front view
