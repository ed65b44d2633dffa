"""`ptm diagnose sptm`: do SPTM's learned networks use their inputs, and do SPTM's published thresholds suit them.

On each test house's exploration sequences, pairs are drawn by SPTM's own training rules
(`ptm.learn.samples`) and read through the components navigation uses (`HouseContext.reach(sptm=True)`,
`HouseContext.controller(sptm=True)`), so a figure here is what the navigator sees:

- retrieval: ROC AUC on SPTM's temporal labels (frames within `networks.sptm.horizon_steps` against frames
  `networks.sptm.negative_gap_steps` or more apart) and on Table 4's spatial one (the two places within
  `nav.localization.radius_m`); the share of positives and of negatives scoring at least s_reach
  (`nav.sptm.waypoint_threshold`) and s_local (`nav.sptm.local_threshold`); beside it the same network with
  its first frame replaced by a random place of the house (an input it does not use leaves its AUC where it
  was; one it uses drops to 0.5) and the cosine of the two front-view embeddings (nothing trained). Two
  ceilings: the temporal AUC of the pairs' distance alone (a perfect place recogniser, blind to heading),
  and the network's AUC within bands of the two views' heading difference (`TURN_BANDS_DEG`), since one
  front view cannot match another facing away from it.
- locomotion: how often its most probable action is the one taken towards a frame up to
  `networks.sptm.action_horizon` ahead, beside the same network shown a random place as its target and the
  commonest action's share.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.metrics import roc_auc_score

from ptm.config import Params
from ptm.data.observations import Observation, load_sequence
from ptm.experiments.common import scene_houses
from ptm.experiments.context import HouseContext
from ptm.learn.samples import Samples, sptm_locomotion_samples, sptm_retrieval_samples
from ptm.models.learned import LearnedController
from ptm.sim.geometry import Pose, wrap_angle

PAIRS_PER_SEQUENCE = 400  # retrieval pairs and locomotion samples drawn from each test-house sequence
TURN_BANDS_DEG = ((0, 45), (45, 90), (90, 180))  # heading differences of a pair's two views, upper bound included


def request_observation(context: HouseContext, request: np.ndarray, bins: int) -> Observation:
    """The observation a sample's (house, node, direction bin) names: at the node, facing the bin's direction."""
    x, y = context.truth.lattice.positions[int(request[1])]
    return context.observe(Pose(float(x), float(y), 2 * np.pi * int(request[2]) / bins))


def cosine(first: Observation, second: Observation) -> float:
    """The cosine of the two observations' front-view embeddings (nothing trained; NaN for the oracles' bare
    observations)."""
    if first.embedding is None or second.embedding is None:
        return float("nan")
    a, b = (np.asarray(obs.embedding, np.float64)[0] for obs in (first, second))
    return float(a @ b / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-12))


def auc(labels: np.ndarray, scores: np.ndarray) -> float:
    """ROC AUC, NaN where the labels hold one class or a score is missing."""
    if not len(labels) or not 0 < labels.mean() < 1 or np.isnan(scores).any():
        return float("nan")
    return float(roc_auc_score(labels, scores))


def retrieval_rows(context: HouseContext, samples: Samples, bins: int, rng: np.random.Generator) -> dict[str, list]:
    """Each pair's temporal label, spatial distance, heading difference, score, score with a random first frame,
    and cosine."""
    reach = context.reach(sptm=True)
    out: dict[str, list] = {
        "temporal": [],
        "distance_m": [],
        "turn_deg": [],
        "score": [],
        "random_first": [],
        "cosine": [],
    }
    for request, label in zip(samples.requests, samples.labels):
        first, second = (request_observation(context, part, bins) for part in request)
        out["temporal"].append(bool(label > 0.5))
        out["distance_m"].append(first.true_pose.distance(second.true_pose))
        out["turn_deg"].append(abs(math.degrees(wrap_angle(first.true_pose.theta - second.true_pose.theta))))
        out["score"].append(float(reach.scores(first, [second])[0]))
        out["random_first"].append(float(reach.scores(context.random_observation(rng), [second])[0]))
        out["cosine"].append(cosine(first, second))
    return out


def locomotion_rows(context: HouseContext, samples: Samples, bins: int, rng: np.random.Generator) -> dict[str, list]:
    """Each sample's taken action, the network's most probable action (navigation draws from its softmax, as
    SPTM's code does), and that action towards a random place."""
    controller = context.controller(sptm=True)

    def action(now: Observation, target: Observation) -> int:
        if isinstance(controller, LearnedController):
            return int(controller.logits(now, target, None).argmax())
        controller.reset()
        return int(controller.act(now, target, None))

    out: dict[str, list] = {"taken": [], "action": [], "random_target": []}
    for request, label in zip(samples.requests, samples.labels):
        now, ahead = (request_observation(context, part, bins) for part in request)
        out["taken"].append(int(label))
        out["action"].append(action(now, ahead))
        out["random_target"].append(action(now, context.random_observation(rng)))
    return out


def retrieval_summary(rows: dict[str, list], params: Params) -> dict[str, Any]:
    """The retrieval figures of the module docstring, from every house's pairs."""
    temporal, score = np.array(rows["temporal"]), np.array(rows["score"])
    distance, turn = np.array(rows["distance_m"]), np.array(rows["turn_deg"])
    near = distance <= params.nav.localization.radius_m
    nav = params.nav
    above = {
        f"{name}_{which}": float((score[chosen] >= threshold).mean()) if chosen.any() else float("nan")
        for name, threshold in (("s_reach", nav.sptm.waypoint_threshold), ("s_local", nav.sptm.local_threshold))
        for which, chosen in (("positives", temporal), ("negatives", ~temporal))
    }
    return {
        "pairs": int(len(score)),
        "positive_fraction": float(temporal.mean()),
        "auc_temporal": auc(temporal, score),
        "auc_temporal_random_first": auc(temporal, np.array(rows["random_first"])),
        "auc_temporal_cosine": auc(temporal, np.array(rows["cosine"])),
        "auc_spatial": auc(near, score),
        "auc_spatial_cosine": auc(near, np.array(rows["cosine"])),
        "auc_temporal_place": auc(temporal, -distance),
        "auc_temporal_by_turn": {
            f"{low}-{high}": {"pairs": int(chosen.sum()), "auc": auc(temporal[chosen], score[chosen])}
            for low, high in TURN_BANDS_DEG
            for chosen in [(turn >= low) & ((turn < high) | (high == TURN_BANDS_DEG[-1][1]))]
        },
        "score_quantiles": {f"{q:g}": float(np.quantile(score, q)) for q in (0.1, 0.5, 0.9)},
        "share_above": above,
    }


def locomotion_summary(rows: dict[str, list]) -> dict[str, Any]:
    """The locomotion figures of the module docstring, from every house's samples."""
    taken = np.array(rows["taken"])
    return {
        "samples": int(len(taken)),
        "agreement": float((np.array(rows["action"]) == taken).mean()),
        "agreement_random_target": float((np.array(rows["random_target"]) == taken).mean()),
        "commonest_action_share": float(np.bincount(taken, minlength=3).max() / len(taken)),
    }


def sptm_diagnosis(params: Params, data_dir: Path, pairs: int = PAIRS_PER_SEQUENCE) -> dict[str, Any]:
    """What limits SPTM's learned retrieval and locomotion networks, on the test houses (module docstring)."""
    networks = params.networks
    bins = networks.heading_bins
    retrieval: dict[str, list] = {}
    locomotion: dict[str, list] = {}
    for index, name in enumerate(scene_houses(data_dir, "test")):
        context = HouseContext.open(params, data_dir, name, with_pixels=False)
        try:
            for sequence in range(params.explore.sequences_per_house):
                rng = np.random.default_rng(np.random.SeedSequence(params.seed, spawn_key=(53, index, sequence)))
                rows = load_sequence(Path(data_dir) / "explore", name, sequence)
                drawn = sptm_retrieval_samples(
                    context.truth,
                    0,
                    rows,
                    pairs,
                    bins,
                    networks.sptm.horizon_steps,
                    networks.sptm.negative_gap_steps,
                    rng,
                )
                for key, values in retrieval_rows(context, drawn, bins, rng).items():
                    retrieval.setdefault(key, []).extend(values)
                moves = sptm_locomotion_samples(context.truth, 0, rows, pairs, bins, networks.sptm.action_horizon, rng)
                for key, values in locomotion_rows(context, moves, bins, rng).items():
                    locomotion.setdefault(key, []).extend(values)
        finally:
            context.close()
    return {
        "components": params.components,
        "retrieval": retrieval_summary(retrieval, params),
        "locomotion": locomotion_summary(locomotion),
    }
