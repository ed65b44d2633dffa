"""The learned components: trained networks behind the same interfaces as the oracles.

Observations carry their embedding row (`ptm.learn.embeddings.EmbeddingObserver`): the frozen
encoder's output at every cache direction, index 0 at the observation's heading. A network takes the
rows it needs: the four network views (PTM's C and L), the front view (SPTM's networks) or any
direction (R's candidate rotations).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from typing import Any, Protocol, cast

import numpy as np
import torch

from ptm.data.observations import Observation
from ptm.errors import InputError
from ptm.models.components import PoseHint, Rotation
from ptm.models.flow_bearing import flow_bearing
from ptm.models.inputs import POSE_FEATURES, hint_vector, network_view_indices, round_offsets
from ptm.models.lockstep import product
from ptm.models.memo import Memo, digest
from ptm.models.networks import FoldedHead
from ptm.models.platt import ScoreCalibration
from ptm.models.trained import TrainedHead
from ptm.sim.geometry import Pose, wrap_angle
from ptm.sim.motion import Action

TUPLES_KEPT = 256  # candidate tuples whose digests and parts a `LearnedReachability` keeps by id (then it starts over)


def _embedding(observation: Observation, own: str | None = None) -> np.ndarray:
    """The observation's row of cached embeddings: the shared encoder's, or network `own`'s own encoder's."""
    if own is not None:
        if own not in observation.own_embeddings:
            raise InputError(
                f"{own} has an encoder of its own, but this observation carries no row of its cache: `ptm train "
                f"{own}` caches the houses SPTM navigates in (every split but train)"
            )
        return observation.own_embeddings[own]
    if observation.embedding is None:
        raise InputError(
            "learned components need observations with embeddings (components: learned opens the "
            "embedding cache; an oracle-only context has none)"
        )
    return observation.embedding


def own_encoder_of(module: TrainedNetwork, network: str | None = None) -> str | None:
    """The network's name (`network`, or its hyperparameters') when it was trained through an encoder of its own
    (its rows come from its own cache), else None (the shared encoder's)."""
    return (network or str(module.hparams["network"])) if module.hparams.get("end_to_end") else None


def head_digest(head: FoldedHead, *settings: Any) -> str:
    """sha256 of a folded head's float64 layers and the settings a wrapper reads its inputs with: two wrappers
    with equal digests give equal answers for equal observations."""
    digest = hashlib.sha256(json.dumps([str(setting) for setting in settings]).encode())
    for weight, bias in head.layers:
        digest.update(weight.tobytes())
        digest.update(bias.tobytes())
    return digest.hexdigest()


class TrainedNetwork(Protocol):
    """A trained network with its head (`ptm.models.networks`) and its hyperparameters: a
    `ptm.models.trained.TrainedHead`, or the Lightning module that trained it; the wrappers below run the head
    alone, on cached embeddings."""

    head: Any

    @property
    def hparams(self) -> Mapping[str, Any]:
        """The hyperparameters it was built with."""

    def eval(self) -> Any:
        """The network in inference mode (batch norm on its running statistics)."""


def folded_head(module: TrainedNetwork) -> FoldedHead:
    """The network's head as `FoldedHead`: a loaded network's one shared fold (`TrainedHead.folded`), a Lightning
    module's folded afresh (its weights may have moved since)."""
    if isinstance(module, TrainedHead):
        return module.folded
    return FoldedHead(module.head.first, module.head.rest)


def unit_rows(vectors: np.ndarray) -> np.ndarray:
    """Each row of a 2-D array scaled to unit length (a zero row stays zero)."""
    return vectors / np.maximum(np.linalg.norm(vectors, axis=1, keepdims=True), 1e-12)


def alignment_parts(views: np.ndarray) -> np.ndarray:
    """(N, K, D) direction embeddings -> (N, K + 1, D) float64: each direction's unit vector, then the unit
    mean (`panorama_descriptor`), what `alignment_rows` compares; in float64, so that a pair's cosines do not
    move with how many pairs are compared at once (docs/choices.md, "The learned networks")."""
    views = views.astype(np.float64)
    return np.concatenate(
        [unit_rows(views.reshape(-1, views.shape[2])).reshape(views.shape), unit_rows(views.mean(1))[:, None]], axis=1
    )


def alignment_rows(query: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """`ptm.models.networks.alignment_features` of one query against N candidates, in numpy, from their
    `alignment_parts` ((K + 1, D) and (N, K + 1, D)) -> (N, 4 K + 1) float64."""
    count = query.shape[0] - 1
    cosines = np.matmul(candidates[:, :count], query[:count].T).transpose(0, 2, 1)  # [n, k, j]: A's k, B's j
    directions = np.arange(count)
    by_rotation = cosines[:, directions[None, :], (directions[:, None] + directions[None, :]) % count]
    profile = by_rotation.mean(2)
    at_best = by_rotation[np.arange(len(cosines)), profile.argmax(1)]
    descriptors = (candidates[:, count] * query[count]).sum(1)  # per row: a matrix-vector product's rows move with N
    return np.concatenate(
        [
            np.sort(profile, 1)[:, ::-1],
            at_best,
            descriptors[:, None],
            np.sort(cosines.max(2), 1),
            np.sort(cosines.max(1), 1),
        ],
        axis=1,
    )


def view_indices(module: TrainedNetwork, bins: int) -> np.ndarray:
    """Which entries of an embedding row the pair network takes (4 network views, or the front view)."""
    views = module.hparams["views"]
    return network_view_indices(bins, views) if views > 1 else np.zeros(1, dtype=np.int64)


class LearnedReachability:
    """L (or SPTM's retrieval network): scores against candidates, each candidate's own part computed once;
    L's logits go through its `calibration` (`ptm.models.platt`), SPTM's through a plain sigmoid.

    A candidate's part is kept per observation, so a map growing during exploration or localization over
    N vertices costs one small batched pass per query: for a split first layer, W [e_q; e_v] = W1 e_q +
    W2 e_v, the part is W2 e_v; for L's comparison head, the candidate's `alignment_parts`; for a siamese head
    (SPTM's retrieval), the candidate's views.

    Candidates handed as a tuple (SPTM's navigator its memory, PTM's its next vertex, every step) also keep
    their scores per query in `memo`, by digests of the candidates' and the query's network views: an agent
    standing, turning back or stuck against a wall, or another episode of its group passing by, sees a
    lattice node's cached view again and gets the same scores without a second pass (`ptm.models.memo`).
    """

    def __init__(self, module: TrainedNetwork, calibration: ScoreCalibration | None = None) -> None:
        self.module = module.eval()
        self.calibration = calibration or ScoreCalibration()
        self.memo: Memo[np.ndarray] = Memo()
        self.head = folded_head(module)
        self.compares = bool(module.hparams["compare"])
        self.siamese = bool(module.hparams.get("siamese", False))
        if not self.compares and not self.siamese:  # the split first layer: query and candidate halves, and its bias
            width = module.hparams["views"] * module.hparams["embedding"]
            first, self._bias = self.head.layers[0]
            self._w_query, self._w_candidate = first[:width], first[width : 2 * width]
        self._parts: dict[int, tuple[Observation, np.ndarray]] = {}
        self._tuples: dict[int, tuple[tuple[Observation, ...], bytes, np.ndarray]] = {}  # by id: digest, parts
        self._indices: np.ndarray | None = None
        self._own = own_encoder_of(module)

    @property
    def fingerprint(self) -> str:
        """What fixes its answers: the folded head, its calibration and how it reads the embedding rows."""
        hparams = self.module.hparams
        return head_digest(
            self.head, "reach", self.calibration, self.compares, self.siamese, self._own, hparams["views"]
        )

    def _views(self, observation: Observation) -> np.ndarray:
        row = _embedding(observation, self._own)
        if self._indices is None:
            self._indices = view_indices(self.module, len(row))
        return row[self._indices]  # float16 as cached: the float64 parts and products take it exactly

    def _candidate_parts(self, candidates: Sequence[Observation]) -> tuple[np.ndarray, bytes | None]:
        """The candidates' stacked parts, and for a tuple the digest of their views (kept by the tuple's id)."""
        kept = self._tuples.get(id(candidates))
        if kept is not None and kept[0] is candidates:  # SPTM's navigator hands the same tuple every step
            return kept[2], kept[1]
        missing = [obs for obs in candidates if id(obs) not in self._parts]
        if missing:
            views = np.stack([self._views(obs) for obs in missing])
            if self.compares:
                parts = alignment_parts(views)
            elif self.siamese:  # siamese features need the candidate's views themselves
                parts = views.reshape(len(missing), -1).astype(np.float64)
            else:
                parts = views.reshape(len(missing), -1) @ self._w_candidate
            for obs, part in zip(missing, parts):
                self._parts[id(obs)] = (obs, part)
        stacked = np.stack([self._parts[id(obs)][1] for obs in candidates])
        if not isinstance(candidates, tuple):
            return stacked, None
        if len(self._tuples) >= TUPLES_KEPT:
            self._tuples.clear()
        views_digest = digest(*(self._views(obs) for obs in candidates))
        self._tuples[id(candidates)] = (candidates, views_digest, stacked)
        return stacked, views_digest

    def scores(self, query: Observation, candidates: Sequence[Observation]) -> np.ndarray:
        """L(query, candidate) for every candidate: the calibrated probabilities of `logits`."""
        return self.calibration(self.logits(query, candidates))

    def logits(self, query: Observation, candidates: Sequence[Observation]) -> np.ndarray:
        """The network's logit for every candidate (float64), before any calibration."""
        if not len(candidates):
            return np.zeros(0)
        parts, candidates_digest = self._candidate_parts(candidates)
        views = self._views(query)
        if candidates_digest is None:
            return self._logits(query, views, parts)
        return self.memo.get((candidates_digest, digest(views)), lambda: self._logits(query, views, parts)).copy()

    def _logits(self, query: Observation, views: np.ndarray, parts: np.ndarray) -> np.ndarray:
        """The head's logits (float64) of the query's `views` against the candidates' stacked `parts`."""
        if self.compares:  # the comparison head's features of the query against every candidate, in numpy
            known = self._parts.get(id(query))  # a map vertex asking about others: its parts are kept
            logits = self.head(
                alignment_rows(known[1] if known is not None else alignment_parts(views[None])[0], parts)
            )
        elif self.siamese:
            mine = np.broadcast_to(views.ravel().astype(np.float64), parts.shape)
            logits = self.head(np.concatenate([mine, parts, mine * parts, np.abs(mine - parts)], axis=1))
        else:
            logits = self.head.after_first(parts + views.ravel() @ self._w_query + self._bias)
        return logits[:, 0]  # the folded head's float64


class LearnedRotation:
    """R: three rounds of 4-way narrowing over the candidate rotations of one panorama (section 4.1.3).

    The paper matches A's four candidate views with one view of B (its front). With the module's
    `matched_views` m above 1, each round also matches B's other views, m evenly spaced ones, each with
    A's candidates turned by as much, and a candidate's score is the sum of its m scores (the product of
    the m softmaxes): our departure, read from the paper's "4-way cross matching ... more reliable".
    """

    def __init__(self, module: TrainedNetwork) -> None:
        self.module = module.eval()
        self.bins, self.rounds = module.hparams["bins"], module.hparams["rounds"]
        matched = module.hparams["matched_views"]
        self.matched = np.arange(matched) * (self.bins // matched)  # B's directions, in bins
        self.scorer = folded_head(module)  # stacked (candidate, B view) rows -> score
        self.memo: Memo[float] = Memo()  # rotations by digests of a's and b's embedding rows
        self._own = own_encoder_of(module, "r")

    @property
    def fingerprint(self) -> str:
        """What fixes its answers: the folded scorer and its rounds, bins, matched views and encoder."""
        return head_digest(self.scorer, "rotation", self.bins, self.rounds, self.matched.tolist(), self._own)

    def rotation(self, a: Observation, b: Observation) -> float:
        """The counter-clockwise rotation from a's heading to b's, kept in `memo` by the two embedding rows: an
        agent that turns on the spot or meets a wall, or another episode of its group, sees a lattice node's
        cached view again."""
        key = digest(_embedding(a, self._own), _embedding(b, self._own))
        return self.memo.get(key, lambda: self.rotations([(a, b)])[0])

    def rotations(self, pairs: Sequence[tuple[Observation, Observation]]) -> list[float]:
        """`rotation` of many pairs, narrowed side by side (one head pass per round for all of them)."""
        rows_a = np.stack([_embedding(a, self._own) for a, _ in pairs]).astype(np.float32)
        matched = len(self.matched)
        views_b = np.stack([_embedding(b, self._own)[self.matched] for _, b in pairs]).astype(np.float32)[:, None]
        views_b = views_b.repeat(4, axis=1)  # (pairs, 4 candidates, matched, D)
        centres, every = np.zeros(len(pairs), dtype=np.int64), np.arange(len(pairs))
        for round_index in range(self.rounds):
            candidates = centres[:, None] + round_offsets(round_index, self.bins)[None, :]
            directions = (candidates[:, :, None] + self.matched[None, None, :]) % self.bins
            views = rows_a[every[:, None, None], directions]
            rounds = np.zeros((len(pairs), 4, matched, self.rounds), np.float32)
            rounds[..., round_index] = 1.0
            stacked = np.concatenate([views, views_b, views * views_b, np.abs(views - views_b), rounds], axis=3)
            scores = self.scorer(stacked.reshape(len(pairs) * 4 * matched, -1)).reshape(len(pairs), 4, matched)
            centres = candidates[every, scores.sum(axis=2).argmax(1)]
        return [wrap_angle(2 * math.pi * int(centre) / self.bins) for centre in centres]


class LearnedController:
    """C (with or without the pose hint) or SPTM's locomotion network.

    With `sampled`, each action is drawn from the policy's softmax, as actor-critic trained it; otherwise
    it is the most probable one. An episode's draws are seeded by `seed` and the episode's first pose, so
    they do not depend on which episodes ran before it in the same process.
    """

    def __init__(self, module: TrainedNetwork, sampled: bool = False, seed: int = 0) -> None:
        self.module = module.eval()
        self.head = folded_head(module)
        self.uses_hint = module.hparams["network"] == "c"
        self.sampled, self.seed = sampled, seed
        self._indices: np.ndarray | None = None
        self._rng: np.random.Generator | None = None
        self._own = own_encoder_of(module)

    def reset(self) -> None:
        """A new episode: its draws are seeded by its first pose."""
        self._rng = None

    def _draw(self, logits: np.ndarray, pose: Pose) -> int:
        if self._rng is None:
            start = (round(value * 1000) % 2**32 for value in (pose.x, pose.y, pose.theta))  # mm, mrad
            self._rng = np.random.default_rng([self.seed, *start])
        weights = np.exp(logits - logits.max())
        cumulative = (weights / weights.sum()).cumsum()  # Generator.choice(p=...)'s own draw, without its checks
        return int((cumulative / cumulative[-1]).searchsorted(self._rng.random(), side="right"))

    def logits(self, current: Observation, target: Observation, hint: PoseHint | None) -> np.ndarray:
        """The policy's three action logits (float64) for this observation, target and hint."""
        rows = [_embedding(current, self._own), _embedding(target, self._own)]
        if self._indices is None:
            self._indices = view_indices(self.module, len(rows[0]))
        pose = [hint_vector(hint if self.uses_hint else None)] if self.module.hparams["pose"] else []
        inputs = np.concatenate(
            [np.concatenate([row[self._indices] for row in rows]).astype(np.float32).ravel(), *pose]
        )[None, :]
        if self.module.hparams["control"]:  # C's head compares the two panoramas' directions first
            return product((self.module.head, "control"), self._control_logits, inputs)[0, :3]
        return self.head(inputs)[0, :3]  # the folded head's float64

    def _control_logits(self, inputs: np.ndarray) -> np.ndarray:
        """The folded head's outputs for rows of [A's views; B's views; the pose input] (float32): the control
        head's features of them first (torch, row by row the same in any batch)."""
        views, pose = len(cast(np.ndarray, self._indices)), bool(self.module.hparams["pose"])
        width = (inputs.shape[1] - POSE_FEATURES * pose) // 2
        now, there = (
            torch.from_numpy(inputs[:, at * width : (at + 1) * width]).reshape(len(inputs), views, -1) for at in (0, 1)
        )
        extra = torch.from_numpy(inputs[:, 2 * width :]) if pose else None
        with torch.no_grad():
            features = self.module.head.features(now, there, extra).numpy()
        return self.head(features)

    def act(self, current: Observation, target: Observation, hint: PoseHint | None) -> Action:
        """An action drawn from the policy (`sampled`) or its most probable one."""
        logits = self.logits(current, target, hint)
        return Action(self._draw(logits, current.true_pose) if self.sampled else int(logits.argmax()))


class LearnedTargetFix:
    """C's visual fix: the trained locator places a target in sight from the two panoramas, the target's turned
    to the agent's heading by R's estimate of the rotation between them. With `flow_window`, the locator says
    whether the target is in sight and how far it is, and `flow_bearing` says in which direction.

    The navigator asks about one target step after step, and an agent turning on the spot or pushing against
    a wall, or another episode of its group, sees a lattice node's cached view again: answers are kept in
    `memo` by both embedding rows and R's turn, and a view seen again at the same turn gets its answer without
    the locator's pass.
    """

    def __init__(self, module: TrainedNetwork, rotation: Rotation, flow_window: int = 0) -> None:
        self.module = module.eval()
        self.rotation = rotation
        self.flow_window = flow_window  # > 0: the bearing is `flow_bearing`'s over this many bins each way
        self._indices: np.ndarray | None = None
        self.memo: Memo[Pose | None] = Memo()

    def locate(self, current: Observation, target: Observation) -> Pose | None:
        """The target's (x, y) in the agent's frame (heading 0); None when the locator says it is not in sight."""
        bins = len(_embedding(target))
        turn = self.rotation.rotation(current, target)  # the target's heading less the agent's
        shift = round(-turn / (2 * math.pi) * bins) % bins
        key = (digest(_embedding(current), _embedding(target)), shift)
        return self.memo.get(key, lambda: self._placed(current, target, shift))

    def _located(self, pairs: np.ndarray) -> np.ndarray:
        """The locator's (x, y, visibility logit) for (B, 2, directions, D) pairs of (agent's, target's) views."""
        with torch.no_grad():
            return self.module.head(torch.from_numpy(pairs[:, 0]), torch.from_numpy(pairs[:, 1])).numpy()

    def _placed(self, current: Observation, target: Observation, shift: int) -> Pose | None:
        now, there = _embedding(current), _embedding(target)
        bins = len(there)
        if self._indices is None:
            self._indices = network_view_indices(bins, self.module.hparams["directions"])
        aligned = there[(shift + self._indices) % bins]  # the target's panorama at the agent's heading
        pair = np.stack([now[self._indices], aligned]).astype(np.float32)[None]  # (1, 2, directions, D)
        x, y, visible = product((self.module.head, "locate"), self._located, pair)[0].tolist()
        if visible <= 0:
            return None
        if not self.flow_window:
            return Pose(x, y, 0.0)
        turned = there[(shift + np.arange(bins)) % bins].astype(np.float32)  # the whole row at the agent's heading
        bearing, distance = flow_bearing(now.astype(np.float32), turned, self.flow_window), math.hypot(x, y)
        return Pose(distance * math.cos(bearing), distance * math.sin(bearing), 0.0)
