"""`ptm diagnose sptm`: SPTM's networks read through navigation's inputs, checked against the training side's
modules on the embedding cache, and its summaries worked out by hand."""

import numpy as np
import pytest
import torch

from ptm.diagnose.sptm import locomotion_rows, locomotion_summary, retrieval_rows, retrieval_summary, sptm_diagnosis
from ptm.learn.samples import sptm_locomotion_samples, sptm_retrieval_samples


def test_the_summaries_count_each_share_by_hand(micro_learned):
    nav = micro_learned.nav
    reach, local = nav.sptm.waypoint_threshold, nav.sptm.local_threshold  # 0.95 and 0.7
    rows = {
        "temporal": [True, True, True, False, False],
        "distance_m": [0.5, 1.0, 3.0, 1.4, 6.0],  # within 1.5 m: the first, second and fourth
        "turn_deg": [10.0, 100.0, 20.0, 45.0, 180.0],  # 0-45: the first and third; 45-90: the fourth; 90-180: 2, 5
        "score": [0.99, 0.8, 0.3, 0.96, 0.1],
        "random_first": [0.5, 0.5, 0.5, 0.5, 0.5],
        "cosine": [0.9, 0.7, 0.2, 0.95, 0.1],
    }
    summary = retrieval_summary(rows, micro_learned)
    assert (reach, local) == (0.95, 0.7)
    assert summary["share_above"] == {
        "s_reach_positives": pytest.approx(1 / 3),  # 0.99 of 0.99, 0.8, 0.3
        "s_reach_negatives": pytest.approx(1 / 2),  # 0.96 of 0.96, 0.1
        "s_local_positives": pytest.approx(2 / 3),
        "s_local_negatives": pytest.approx(1 / 2),
    }
    # temporal: positives 0.99, 0.8, 0.3 against negatives 0.96, 0.1: 4 of 6 pairs ranked right
    assert summary["auc_temporal"] == pytest.approx(4 / 6)
    assert summary["auc_temporal_random_first"] == pytest.approx(0.5)  # every score tied
    # spatial: near 0.99, 0.8, 0.96 against far 0.3, 0.1: all 6 ranked right
    assert summary["auc_spatial"] == pytest.approx(1.0)
    # the distance alone: positives 0.5, 1.0, 3.0 m against negatives 1.4, 6.0 m; only 3.0 > 1.4 ranked wrong
    assert summary["auc_temporal_place"] == pytest.approx(5 / 6)
    by_turn = summary["auc_temporal_by_turn"]
    assert [by_turn[band]["pairs"] for band in ("0-45", "45-90", "90-180")] == [2, 1, 2]
    assert np.isnan(by_turn["0-45"]["auc"]) and np.isnan(by_turn["45-90"]["auc"])  # positives alone, a negative alone
    assert by_turn["90-180"]["auc"] == pytest.approx(1.0)  # 0.8 (positive) above 0.1
    moves = locomotion_summary({"taken": [0, 0, 1, 2], "action": [0, 1, 1, 0], "random_target": [2, 2, 2, 2]})
    assert moves == {"samples": 4, "agreement": 0.5, "agreement_random_target": 0.25, "commonest_action_share": 0.5}


def test_the_probe_scores_what_the_trained_modules_score_on_the_cached_views(micro_trained, micro_learned):
    from ptm.data.observations import load_sequence
    from ptm.experiments.context import HouseContext
    from ptm.learn.modules import PairModule
    from ptm.learn.store import embedding_tables, load_weights, weights_path
    from ptm.learn.views import CachedViews
    from ptm.sim.house import split_houses

    root, networks = micro_trained["root"], micro_learned.networks
    name = split_houses(root, "test")[0]
    bins = networks.heading_bins
    views = CachedViews([embedding_tables(micro_learned, root, [name])[name]])
    rows = load_sequence(root / "explore", name, 0)
    context = HouseContext.open(micro_learned, root, name, with_pixels=False)
    try:
        rng = np.random.default_rng(5)
        pairs = sptm_retrieval_samples(context.truth, 0, rows, 24, bins, 20, 100, rng)
        probed = retrieval_rows(context, pairs, bins, np.random.default_rng(6))
        moves = sptm_locomotion_samples(context.truth, 0, rows, 24, bins, 5, rng)
        acted = locomotion_rows(context, moves, bins, np.random.default_rng(7))
    finally:
        context.close()
    retrieval = load_weights(weights_path(root, "sptm_retrieval"), "sptm_retrieval", PairModule)
    locomotion = load_weights(weights_path(root, "sptm_locomotion"), "sptm_locomotion", PairModule)
    with torch.no_grad():
        cached = views.gather(pairs.requests)
        expected = torch.sigmoid(retrieval(cached)[:, 0].double()).numpy()
        actions = locomotion(views.gather(moves.requests))[:, :3].argmax(1).numpy()
    assert np.array(probed["score"]) == pytest.approx(expected, abs=1e-5)
    first, second = cached[:, 0].double().numpy(), cached[:, 1].double().numpy()
    cosines = (first * second).sum(1) / np.linalg.norm(first, axis=1) / np.linalg.norm(second, axis=1)
    assert np.array(probed["cosine"]) == pytest.approx(cosines, abs=1e-6)
    positions = context.truth.lattice.positions[pairs.requests[:, :, 1]]
    assert np.array(probed["distance_m"]) == pytest.approx(np.hypot(*(positions[:, 0] - positions[:, 1]).T))
    assert probed["temporal"] == (pairs.labels > 0.5).tolist()
    assert acted["action"] == actions.tolist() and acted["taken"] == moves.labels.tolist()
    assert probed["random_first"] != probed["score"]  # another first frame: other scores


def test_the_probe_draws_its_pairs_from_every_test_sequence(micro_trained, micro_learned):
    result = sptm_diagnosis(micro_learned, micro_trained["root"], pairs=10)
    sequences = micro_learned.explore.sequences_per_house * micro_learned.world.test_houses
    assert result["locomotion"]["samples"] == 10 * sequences
    assert 0 < result["retrieval"]["pairs"] <= 10 * sequences  # a frame with no frame far enough gives no negative
    assert 0.0 <= result["retrieval"]["auc_temporal"] <= 1.0
