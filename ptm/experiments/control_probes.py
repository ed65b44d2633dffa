"""Controllers with an input replaced, and baselines, on Table 5's pairs: the `c_vision` experiment's runs
(`ptm.experiments.vision`), which `ptm diagnose c-vision` prints as JSON (`ptm.diagnose.c_vision`).

Every probe drives the same test-house pairs: Table 5's (frames of the exploration sequences whose
straight distance lies within `tolerance_m` of 0.5, 1, 3 and 5 m, at most
`oracle.calibration_max_gap_steps` steps apart, the target later in the sequence), the hint composed from the noisy odometry between them,
success within `nav.success_radius_m` in `training.c.budget_steps` steps, the same motion noise stream
per pair for every probe. The probes:
- `c`: the trained C as it is;
- `c_random_target`: C shown, as its target, the panorama of a random place of the house (a lattice
  node at a random heading); its hint still points at the true target;
- `c_frozen_view`: C keeps seeing the observation it started from;
- `blind`: no images, the hint alone: turn towards its bearing when it lies more than half a turn off,
  else forward;
- `expert`: the full-map expert (true pose, the whole house's occupancy), on the geodesic path, steering
  as the local oracle C does (`oracle.c_steer_tolerance_deg`);
- `teacher`: the local oracle C that C imitates (`ptm.learn.imitation`): it knows the occupancy near it and
  sees its target only in sight and close;
- `expert_at_node`, `teacher_at_node`: the same two planning and steering as if they stood where C's
  observation is read, the lattice node nearest the agent facing its heading bin (they still know the
  target's true position, and judge a blocked step by the true pose): what the cached views' resolution
  leaves a controller that knows the walls;
- `random`: uniformly random actions.
C without delta p (it drives navigation's last leg) gets `nohint_c`, `nohint_c_random_target` and
`nohint_c_frozen_view`, SPTM's locomotion network `sptm_c`, `sptm_c_random_target` and `sptm_c_frozen_view`
(neither takes a hint), and C w/o delta p placing its target by the visual fix (`ptm.models.sighted`: C drives
on the fix's placement where it places one, from the views as the probe shows them) `sighted_c`,
`sighted_c_random_target` and `sighted_c_frozen_view`.
A C that scores as well with a random target or a frozen view as it does with its own has not learned
from that input; one that scores no better than `blind` adds nothing to the hint. Beside success, each
probe reports by distance the share of its steps that met an obstacle (`<distance>_collisions_per_step`):
a controller that sees walls seldom drives into them, whatever its hint says.
"""

from __future__ import annotations

import math
import os
import weakref
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ptm.config import Params
from ptm.data.expert import Expert
from ptm.data.ground_truth import GroundTruth
from ptm.data.observations import Observation
from ptm.data.track import distance_pairs
from ptm.data.truth import load_truths
from ptm.errors import InputError
from ptm.learn.control_env import ControlHouse, LocalControlEnv, open_control_houses, split_observation
from ptm.learn.store import embedding_tables, l_calibration, weights_path
from ptm.models.inputs import POSE_FEATURES, hint_vector
from ptm.models.learned import LearnedReachability, LearnedRotation, LearnedTargetFix
from ptm.models.oracles import LocalOracleController
from ptm.models.sighted import FixPlacer
from ptm.models.trained import TrainedHead, load_head
from ptm.parallel import STEP_THREADS, pool_results, torch_threads
from ptm.progress import QUIET_ENV, SLOT_ENV, bar
from ptm.sim.geodesic import inflated_costs
from ptm.sim.geometry import Pose, wrap_angle
from ptm.sim.motion import Action, stayed_put

DISTANCES_M = (0.5, 1.0, 3.0, 5.0)  # (paper) Table 5's goal distances
TOLERANCE_M = 0.2  # (paper) +- 0.2 m
C_PROBES = ("c", "c_random_target", "c_frozen_view")
BASELINES = ("blind", "expert", "teacher", "random", "expert_at_node", "teacher_at_node")


@dataclass(frozen=True)
class ProbePair:
    """One task of the probe: house index, sequence, start and target steps, and its distance class."""

    house: int
    sequence: int
    start: int
    target: int
    distance_m: float


@dataclass(frozen=True)
class ProbeRun:
    """One probe's outcome per pair: whether it reached its target, the steps it took and how many met an
    obstacle."""

    reached: np.ndarray  # (pairs,) bool
    steps: np.ndarray  # (pairs,) int
    collided: np.ndarray  # (pairs,) int

    def collisions_per_step(self, chosen: np.ndarray) -> float | None:
        """The chosen pairs' steps that met an obstacle, as a share of all their steps (None: no steps)."""
        taken = int(self.steps[chosen].sum())
        return float(self.collided[chosen].sum()) / taken if taken else None


def probe_pairs(params: Params, houses: list[ControlHouse], names: list[str], per_distance: int) -> list[ProbePair]:
    """Up to `per_distance` pairs per house and distance, spread over the sequences, seeded by house name."""
    pairs = []
    for index, (house, name) in enumerate(zip(houses, names)):
        rng = np.random.default_rng(np.random.SeedSequence(params.seed, spawn_key=(61, zlib.crc32(name.encode()))))
        for centre in DISTANCES_M:
            for sequence, track in enumerate(house.tracks):
                count = len(range(sequence, per_distance, len(house.tracks)))
                pairs += [
                    ProbePair(index, sequence, start, end, centre)
                    for start, end in distance_pairs(
                        track, count, centre, TOLERANCE_M, params.oracle.calibration_max_gap_steps, rng
                    )
                ]
    return pairs


Policy = Callable[[list[LocalControlEnv], np.ndarray], list[int]]


def network_policy(module: TrainedHead, sampled: bool, seed: int) -> Policy:
    """A trained C (or SPTM's locomotion network, on the front views) acting on the envs' observations."""
    module.eval()
    draws = torch.Generator().manual_seed(seed)
    uses_hint = module.hparams["network"] == "c"

    def act(envs: list[LocalControlEnv], observations: np.ndarray) -> list[int]:
        views, hint = split_observation(torch.from_numpy(observations), envs[0].directions)
        if not uses_hint:
            hint = torch.zeros_like(hint)
        if not module.hparams["control"]:  # SPTM's locomotion: the front view of each
            views = views[:, [0, envs[0].directions]]
        with torch.no_grad():
            logits = module(views, hint)[:, :3]
        chosen = torch.multinomial(torch.softmax(logits, 1), 1, generator=draws)[:, 0] if sampled else logits.argmax(1)
        return chosen.tolist()

    return act


def sighted_policy(hinted: Policy, blind: Policy, placer: FixPlacer | None) -> Policy:
    """C w/o delta p with the visual fix (`ptm.models.sighted`): in each env where `placer` places the target,
    `hinted` (C) acts on that placement as its hint; elsewhere, and everywhere without a placer, `blind` (C w/o
    delta p) acts."""

    def act(envs: list[LocalControlEnv], observations: np.ndarray) -> list[int]:
        placed = [placer.placed(*env.observations()) if placer is not None else None for env in envs]
        sighted = np.array([hint is not None for hint in placed])
        out = np.zeros(len(envs), dtype=np.int64)
        if sighted.any():
            inputs = observations[sighted].copy()
            inputs[:, -POSE_FEATURES:] = np.stack([hint_vector(hint) for hint in placed if hint is not None])
            out[sighted] = hinted([env for env, seen in zip(envs, sighted) if seen], inputs)
        if not sighted.all():
            out[~sighted] = blind([env for env, seen in zip(envs, sighted) if not seen], observations[~sighted])
        return out.tolist()

    return act


def fix_placer(params: Params, data_dir: Path, modules: dict[str, TrainedHead]) -> FixPlacer | None:
    """The visual fix of the learned networks in `modules` (l, r, locator) with L's gate, as navigation builds it;
    None with `nav.fix.enabled: false`."""
    if not params.nav.fix.enabled:
        return None
    fix = LearnedTargetFix(modules["locator"], LearnedRotation(modules["r"]), params.fix_window_bins)
    return FixPlacer(LearnedReachability(modules["l"], l_calibration(params, data_dir)), fix, params.nav.fix.gate_l)


def blind_policy(turn_deg: float) -> Policy:
    """The hint alone: turn towards its bearing when it is more than half a turn off, else forward."""
    half = math.radians(turn_deg) / 2

    def act(envs: list[LocalControlEnv], observations: np.ndarray) -> list[int]:
        out = []
        for env in envs:
            bearing = env.hint.bearing if env.hint is not None else 0.0
            out.append(
                int(Action.FORWARD) if abs(bearing) <= half else int(Action.LEFT if bearing > 0 else Action.RIGHT)
            )
        return out

    return act


def view_pose(env: LocalControlEnv) -> Pose:
    """Where the env's observation of the agent is read from: the lattice node nearest it, facing its heading bin."""
    pose = env.pose
    return env.houses[env.house_index].table.view_pose(pose.x, pose.y, pose.theta)


class TeacherPolicy:
    """The local oracle C that C imitates, one of its own in every env (as the env's teacher is);
    `at_node`: planned and steered from `view_pose`, the lattice node C's observation is read at."""

    def __init__(self, params: Params, truths: list[GroundTruth], at_node: bool = False) -> None:
        self.params, self.truths, self.at_node = params, truths, at_node
        self._teachers: weakref.WeakKeyDictionary[LocalControlEnv, LocalOracleController] = weakref.WeakKeyDictionary()

    def __call__(self, envs: list[LocalControlEnv], observations: np.ndarray) -> list[int]:
        """The teacher's action in every env (it remembers it, to tell a blocked step on the next)."""
        out = []
        for env in envs:
            teacher = self._teachers.get(env)
            if teacher is None:
                teacher = self._teachers[env] = LocalOracleController.of(self.truths[env.house_index], self.params)
            here, target = Observation(None, env.pose), Observation(None, env.target)
            out.append(int(teacher.act(here, target, env.hint, view_pose(env) if self.at_node else None)))
        return out


def random_policy(seed: int) -> Policy:
    """Uniformly random actions."""
    rng = np.random.default_rng(seed)
    return lambda envs, observations: [int(action) for action in rng.integers(len(Action), size=len(envs))]


class ExpertPolicy:
    """The full-map expert towards each env's target: true pose (`at_node`: the pose the env's observation is read
    at), the whole house's cost map, the local oracle C's steer tolerance."""

    def __init__(self, params: Params, truths: list[GroundTruth], at_node: bool = False) -> None:
        self.params, self.at_node = params, at_node
        self.experts = [
            Expert(
                truth.grid,
                inflated_costs(truth.grid, params.world),
                params.explore,
                params.motion,
                tolerance_deg=params.oracle.c_steer_tolerance_deg,
            )
            for truth in truths
        ]
        self._last: weakref.WeakKeyDictionary[LocalControlEnv, tuple[float, float, int]] = weakref.WeakKeyDictionary()

    def __call__(self, envs: list[LocalControlEnv], observations: np.ndarray) -> list[int]:
        """The expert's next action in every env (a forward step that left the env where it was is blocked)."""
        out = []
        for env in envs:
            expert, pose, target = self.experts[env.house_index], env.pose, env.target
            if expert.goal != (target.x, target.y):
                expert.set_goal(target.x, target.y)
            blocked = stayed_put(self._last.get(env), pose)
            action = int(expert.act(view_pose(env) if self.at_node else pose, blocked))
            self._last[env] = (pose.x, pose.y, action)
            out.append(action)
        return out


class ReplacedInputEnv(LocalControlEnv):
    """The control env with one of C's inputs replaced: `frozen_view`, the agent keeps seeing what it saw at the
    start (the hint still moves); `shown_target`, the panorama of that pose is shown as the target (the task and
    its hint stay)."""

    def __init__(
        self,
        params: Params,
        houses: list[ControlHouse],
        with_hint: bool,
        seed: int,
        frozen_view: bool = False,
        shown_target: Pose | None = None,
    ) -> None:
        super().__init__(params, houses, with_hint, seed)
        self.frozen_view, self.shown_target = frozen_view, shown_target
        self._first: Pose | None = None

    def start(self, house: int, start: Pose, target: Pose, relative: Pose | None) -> np.ndarray:
        """Begin the task (see `LocalControlEnv.start`), remembering where it starts."""
        self._first = start
        return super().start(house, start, target, relative)

    def agent_view_pose(self) -> Pose:
        """The start's pose with `frozen_view`, else the agent's."""
        return self._first if self.frozen_view and self._first is not None else super().agent_view_pose()

    def target_view_pose(self) -> Pose:
        """`shown_target`, else the target's pose."""
        return self.shown_target or super().target_view_pose()


def random_place(params: Params, house: ControlHouse, number: int) -> Pose:
    """A random place of the house for pair `number` (a lattice node at a random heading), seeded by the pair."""
    rng = np.random.default_rng([params.seed, number])
    nodes = house.table.lattice.positions
    x, y = nodes[int(rng.integers(len(nodes)))]
    return Pose(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))


def run_probe(
    params: Params,
    houses: list[ControlHouse],
    pairs: list[ProbePair],
    policy: Policy,
    with_hint: bool,
    replace: str | None = None,
    desc: str = "probe",
) -> ProbeRun:
    """Each pair's outcome under `policy`; `replace`: "target" (a random place's panorama) or "view" (the first
    observation kept). Env i's motion noise is seeded by pair i alone, so every probe meets the same."""
    budget, radius = params.training.c.budget_steps, params.nav.success_radius_m
    reached = np.zeros(len(pairs), dtype=bool)
    steps, collided = np.zeros(len(pairs), dtype=np.int64), np.zeros(len(pairs), dtype=np.int64)
    chunk = 256
    with torch_threads(STEP_THREADS), bar(total=len(pairs), desc=desc, leave=False) as progress:
        for first in range(0, len(pairs), chunk):
            batch = pairs[first : first + chunk]
            envs = [
                ReplacedInputEnv(
                    params,
                    houses,
                    with_hint,
                    params.seed + first + offset,
                    frozen_view=replace == "view",
                    shown_target=random_place(params, houses[pair.house], first + offset)
                    if replace == "target"
                    else None,
                )
                for offset, pair in enumerate(batch)
            ]
            observations = []
            for env, pair in zip(envs, batch):
                track = houses[pair.house].tracks[pair.sequence]
                observations.append(
                    env.start(
                        pair.house,
                        track.pose(pair.start),
                        track.pose(pair.target),
                        track.odometry_between(pair.start, pair.target),
                    )
                )
            state = np.stack(observations)
            active = np.array([env.pose.distance(env.target) > radius for env in envs])
            reached[first : first + len(batch)] = ~active
            for _ in range(budget):
                if not active.any():
                    break
                indices = np.flatnonzero(active)
                actions = policy([envs[i] for i in indices], state[indices])
                for index, action in zip(indices, actions):
                    state[index], _, done, truncated, info = envs[index].step(action)
                    steps[first + index] += 1
                    collided[first + index] += bool(info["collided"])
                    if done or truncated:
                        reached[first + index] = bool(done)
                        active[index] = False
            progress.update(len(batch))
    return ProbeRun(reached, steps, collided)


def target_ahead(houses: list[ControlHouse], pairs: list[ProbePair]) -> np.ndarray:
    """Whether each pair's target lies within 90 degrees of the start's heading."""
    ahead = []
    for pair in pairs:
        track = houses[pair.house].tracks[pair.sequence]
        start, target = track.pose(pair.start), track.pose(pair.target)
        bearing = wrap_angle(math.atan2(target.y - start.y, target.x - start.x) - start.theta)
        ahead.append(abs(bearing) < math.pi / 2)
    return np.array(ahead, dtype=bool)


@dataclass(frozen=True)
class ControllerProbe:
    """A probe of a trained controller: the networks it is made of, whether it takes the hint, and what it
    replaces (None, "target" or "view")."""

    networks: tuple[str, ...]
    with_hint: bool
    replace: str | None
    sighted: bool = False  # C w/o delta p placing its target by the visual fix (`sighted_policy`)


SIGHTED_NETWORKS = ("c", "c_nohint", "l", "r", "locator")  # what the sighted probes are made of
NETWORK_PROBES = {
    f"{prefix}{probe}": ControllerProbe(networks, networks == ("c",), replace, sighted)
    for networks, prefix, sighted in (
        (("c",), "", False),
        (("c_nohint",), "nohint_", False),
        (("sptm_locomotion",), "sptm_", False),
        (SIGHTED_NETWORKS, "sighted_", True),
    )
    for probe, replace in zip(C_PROBES, (None, "target", "view"))
}
PROBES = (*NETWORK_PROBES, *BASELINES)


@dataclass
class ProbeOutcomes:
    """Every probe's outcome on the same pairs."""

    names: list[str]  # the houses, by `ProbePair.house`
    pairs: list[ProbePair]
    ahead: np.ndarray  # whether each pair's target lies ahead of its start
    runs: dict[str, ProbeRun]  # probe -> its outcome per pair


def probe_outcomes(
    params: Params,
    data_dir: Path,
    names: list[str],
    probes: tuple[str, ...] = PROBES,
    per_distance: int | None = None,
    workers: int = 1,
) -> ProbeOutcomes:
    """Run `probes` (names from `PROBES`) on the houses `names`' probe pairs; with `workers` > 1, the probes
    shared out over that many worker processes (each probe's outcome depends on its pairs alone, so they are
    the same)."""
    unknown = [probe for probe in probes if probe not in PROBES]
    if unknown:
        raise InputError(f"c-vision: unknown probe {unknown[0]!r} (expected some of {list(PROBES)})")
    workers = min(workers, len(probes))
    if workers <= 1:
        return _probes_here(params, Path(data_dir), names, probes, per_distance)
    environment = {QUIET_ENV: os.environ[QUIET_ENV]} if QUIET_ENV in os.environ else {}
    groups = [probes[slot::workers] for slot in range(workers)]
    calls = [
        (params, data_dir, names, group, per_distance, {**environment, SLOT_ENV: str(slot)})
        for slot, group in enumerate(groups)
    ]
    shares = pool_results(
        _probe_share,
        calls,
        workers,
        ["ptm.experiments.control_probes"],
        STEP_THREADS,
        lambda count: None,
        params.parallel,
    )
    shared = {probe: run for share in shares for probe, run in share.runs.items()}
    first = shares[0]
    return ProbeOutcomes(first.names, first.pairs, first.ahead, {probe: shared[probe] for probe in probes})


def _baselines(params: Params, truths: list[GroundTruth]) -> dict[str, Policy]:
    """The baseline policies by name (`BASELINES`)."""
    seed = params.seed
    policies = (
        blind_policy(params.motion.turn_deg),
        ExpertPolicy(params, truths),
        TeacherPolicy(params, truths),
        random_policy(seed),
        ExpertPolicy(params, truths, at_node=True),
        TeacherPolicy(params, truths, at_node=True),
    )
    return dict(zip(BASELINES, policies))


def _network_policy(params: Params, data_dir: Path, spec: ControllerProbe, modules: dict[str, TrainedHead]) -> Policy:
    """The trained controller a probe drives (its networks loaded into `modules` once)."""
    for name in spec.networks:
        if name not in modules:
            modules[name] = load_head(weights_path(data_dir, name), name)
    sampled, seed = params.training.c.samples_actions, params.seed
    if spec.sighted:
        return sighted_policy(
            network_policy(modules["c"], sampled, seed),
            network_policy(modules["c_nohint"], sampled, seed),
            fix_placer(params, data_dir, modules),
        )
    return network_policy(modules[spec.networks[0]], sampled, seed)


def _probes_here(
    params: Params, data_dir: Path, names: list[str], probes: tuple[str, ...], per_distance: int | None
) -> ProbeOutcomes:
    """`probe_outcomes` in this process."""
    truths = load_truths(params, data_dir, names)
    houses = open_control_houses(params, data_dir, names, embedding_tables(params, data_dir, names), truths)
    per_distance = per_distance or max(1, params.training.table5_pairs_per_house // len(DISTANCES_M))
    pairs = probe_pairs(params, houses, names, per_distance)
    baselines = _baselines(params, truths)
    runs: dict[str, ProbeRun] = {}
    modules: dict[str, TrainedHead] = {}
    try:
        for probe in probes:
            if probe in baselines:
                runs[probe] = run_probe(params, houses, pairs, baselines[probe], True, desc=probe)
                continue
            spec = NETWORK_PROBES[probe]
            policy = _network_policy(params, data_dir, spec, modules)
            runs[probe] = run_probe(params, houses, pairs, policy, spec.with_hint, spec.replace, desc=probe)
    finally:
        for house in houses:
            house.scene.close()
    return ProbeOutcomes(names, pairs, target_ahead(houses, pairs), runs)


def _probe_share(
    params: Params,
    data_dir: Path,
    names: list[str],
    probes: tuple[str, ...],
    per_distance: int | None,
    environment: dict[str, str],
) -> ProbeOutcomes:
    """In a worker: `probe_outcomes` of its share of the probes, its bars on its own slot."""
    os.environ.update(environment)
    return probe_outcomes(params, data_dir, names, probes, per_distance)


def probe_units(outcomes: ProbeOutcomes, probe: str) -> list[dict[str, Any]]:
    """A probe's units, one per pair: its distance class as the setting, 100 where it reached its target, else 0."""
    return [
        {
            "method": probe,
            "setting": pair.distance_m,
            "house": outcomes.names[pair.house],
            "unit": f"{pair.sequence}/{pair.start}/{pair.target}",
            "value": 100.0 * float(hit),
        }
        for pair, hit in zip(outcomes.pairs, outcomes.runs[probe].reached)
    ]
