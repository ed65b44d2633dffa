"""C's eyes: its comparison head, its teacher, the actor-critic's time-outs, the last leg of navigation and
the probes that tell whether C uses its images."""

import math
import shutil
from collections import Counter

import numpy as np
import pytest
import pytorch_lightning as pl
import torch

from ptm.config import ActorCriticParams, ImitationParams, load_params
from ptm.data.observations import Observation
from ptm.diagnose.c_vision import summarize, vision_diagnosis
from ptm.experiments.context import HouseContext
from ptm.experiments.control_probes import (
    DISTANCES_M,
    ProbeOutcomes,
    ProbePair,
    ProbeRun,
    probe_outcomes,
    probe_pairs,
    run_probe,
)
from ptm.learn.actor_critic import ActorCriticModule
from ptm.learn.control_env import LocalControlEnv, control_houses, open_control_houses
from ptm.learn.modules import PairModule, PairSpec
from ptm.learn.store import embedding_tables, load_weights, weights_path
from ptm.learn.train import train
from ptm.models.components import PoseHint
from ptm.models.networks import ControlHead
from ptm.nav.navigators import PTMNavigator
from ptm.sim.geometry import Pose
from ptm.sim.house import split_houses
from ptm.sim.motion import Action
from tests.conftest import REPO, RecordingController, chain_map


def test_control_head_compares_every_direction_of_one_panorama_with_every_direction_of_the_other():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(2, 8, 5)), rng.normal(size=(2, 8, 5))
    hint = rng.normal(size=(2, 3))
    head = ControlHead(8, 5, 4, extra=3, hidden=16)
    features = head.features(*(torch.tensor(x, dtype=torch.float32) for x in (a, b, hint))).numpy()
    cosines = np.array(
        [
            [
                [np.dot(a[n, i], b[n, j]) / np.linalg.norm(a[n, i]) / np.linalg.norm(b[n, j]) for j in range(8)]
                for i in range(8)
            ]
            for n in range(2)
        ]
    )
    views = 2 * 4 * 5
    assert np.allclose(features[:, :20], a[:, [0, 2, 4, 6]].reshape(2, -1), atol=1e-6)  # the four network views
    assert np.allclose(features[:, 20:views], b[:, [0, 2, 4, 6]].reshape(2, -1), atol=1e-6)
    assert np.allclose(features[:, views : views + 64], cosines.reshape(2, -1), atol=1e-5)
    assert np.allclose(features[:, -3:], hint, atol=1e-6)
    bare = ControlHead(8, 5, 4, extra=3, hidden=16, raw=False)
    assert bare.features(*(torch.tensor(x, dtype=torch.float32) for x in (a, b, hint))).shape == (2, 64 + 3)


def test_the_teacher_calls_a_step_blocked_only_when_the_step_taken_was_forward(micro, micro_world):
    context = HouseContext.open(micro, micro_world["root"], micro_world["houses"][0], with_pixels=False)
    try:
        teacher = context.oracle_controller()
        nodes, sight = context.truth.lattice.positions, micro.oracle.c_sight_m
        pairs = [
            (i, j)
            for i in range(len(nodes))
            for j in range(len(nodes))
            if 0.8 < np.hypot(*(nodes[i] - nodes[j])) < sight
        ]
        for i, j in pairs:
            here = Pose(*nodes[i], math.atan2(*(nodes[j] - nodes[i])[::-1]))
            target = Observation(None, Pose(*nodes[j], 0.0))
            teacher.reset()
            if teacher.act(Observation(None, here), target, None) == Action.FORWARD:
                break
        else:
            pytest.fail("no pair in sight with a clear step forward")
        teacher.executed(here, Action.LEFT)  # the learner turned instead; the same pose again: not blocked
        assert teacher.act(Observation(None, here), target, None) == Action.FORWARD
        teacher.executed(here, Action.FORWARD)  # a forward step that went nowhere: blocked, so it turns
        assert teacher.act(Observation(None, here), target, None) != Action.FORWARD
    finally:
        context.close()


class _ConstantValue(torch.nn.Module):
    """A policy whose value is `value` everywhere (uniform actions), with a trained C's hyper-parameters."""

    def __init__(self, like: PairModule, value: float) -> None:
        super().__init__()
        self.hparams, self.value = like.hparams, value
        self.bias = torch.nn.Parameter(torch.zeros(1))

    def forward(self, views, extra=None):
        out = torch.zeros(len(views), 4) + self.bias
        out[:, 3] = self.value
        return out


def _imitation(steps: int, epochs: int = 1, validation_steps: int = 0) -> ImitationParams:
    """Imitation rounds of `steps` labelled steps each, round r's teacher driving with probability 0.5 ** r."""
    return ImitationParams(rounds=1, steps=steps, epochs=epochs, mix=0.5, validation_steps=validation_steps)


def _schedule(params, updates: int, rollout_steps: int, **changes) -> ActorCriticParams:
    """The profile's actor-critic section with these updates, rollout steps and other changes (critic warm-up 0
    unless changed)."""
    update = {"updates": updates, "rollout_steps": rollout_steps, "critic_warmup": 0, **changes}
    return params.training.c.actor_critic.model_copy(update=update)


def test_a_time_out_bootstraps_from_the_value_where_the_task_stopped(micro_trained):
    params = load_params(REPO / "params.yaml", "micro", ["training.c.budget_steps=1", "nav.success_radius_m=0.01"])
    _, houses = control_houses(params, micro_trained["root"], "train")
    policy = _ConstantValue(load_weights(weights_path(micro_trained["root"], "c"), "c", PairModule), 2.0)
    envs = [LocalControlEnv(params, houses, True, seed=index) for index in range(4)]
    module = ActorCriticModule(policy, envs, _schedule(params, 1, 3, gamma=0.5, entropy=0.0), learning_rate=1e-3)
    _, _, returns, rewards = module._rollout()
    # no task can reach a 1 cm radius, so every step ends its one-step task by time-out: its return is its reward
    # plus gamma times the value there (2.0), not the reward alone as for a terminal state
    assert torch.allclose(returns, rewards.flatten() + 0.5 * 2.0, atol=1e-6)


def _updated_after(micro_trained, updates: int, warmup: int) -> tuple[dict, dict]:
    """The trained micro C's weights before and after `updates` actor-critic updates, the first `warmup` the
    critic's, at a learning rate high enough to move every weight a gradient reaches."""
    params = load_params(REPO / "params.yaml", "micro")
    _, houses = control_houses(params, micro_trained["root"], "train")
    policy = load_weights(weights_path(micro_trained["root"], "c"), "c", PairModule)
    before = {name: value.clone() for name, value in policy.state_dict().items()}
    envs = [LocalControlEnv(params, houses, True, seed=index) for index in range(4)]
    schedule = _schedule(params, updates, 3, gamma=0.9, entropy=0.01, critic_warmup=warmup)
    module = ActorCriticModule(policy, envs, schedule, learning_rate=0.05)
    pl.Trainer(max_epochs=1, logger=False, enable_checkpointing=False, enable_progress_bar=False).fit(module)
    for house in houses:
        house.scene.close()
    return before, policy.state_dict()


def test_the_critic_s_warm_up_moves_the_value_alone_and_the_first_acting_update_moves_the_trunk(micro_trained):
    before, warmed = _updated_after(micro_trained, 3, 3)
    changed = {name for name in before if not torch.equal(before[name], warmed[name])}
    last = "head.rest.8"  # fc_trunk's last Linear: rows 0-2 the actions' logits, row 3 the value
    assert changed == {f"{last}.weight", f"{last}.bias"}  # no other weight, and no batch-norm statistic
    for name in changed:
        assert torch.equal(before[name][:3], warmed[name][:3])  # the actions' rows as imitation left them
        assert not torch.equal(before[name][3], warmed[name][3])
    before, acted = _updated_after(micro_trained, 4, 3)
    assert not torch.equal(before["head.first.weight"], acted["head.first.weight"])  # the policy gradient's update
    assert not torch.equal(before[f"{last}.weight"][:3], acted[f"{last}.weight"][:3])


def _reward_env(root, overrides: list[str]) -> LocalControlEnv:
    """The control task on micro's training houses, opened without their truths (as L's rollouts open it)."""
    params = load_params(REPO / "params.yaml", "micro", overrides)
    names = split_houses(root, "train")
    return LocalControlEnv(params, open_control_houses(params, root, names, embedding_tables(params, root, names)))


def test_the_geodesic_reward_is_progress_on_the_distance_round_the_walls(micro_trained):
    root = micro_trained["root"]
    geodesic, straight = _reward_env(root, ["training.c.actor_critic.reward=geodesic"]), _reward_env(root, [])
    truth = geodesic.houses[0].truth  # loaded for the geodesic reward
    nodes = truth.lattice.positions
    apart = np.hypot(*(nodes[:, None] - nodes[None]).transpose(2, 0, 1))
    # two nodes out of each other's sight, the way round at least 1.3 times the straight line, the first metre
    # from one towards the other in the open (so that four steps forward leave its node)
    towards = nodes[None] + (nodes[:, None] - nodes[None]) / np.maximum(apart, 1e-9)[..., None]
    candidates = [
        (a, b)
        for a, b in np.argwhere(~truth.visible & (truth.table > 1.3 * apart) & (apart > 1.0))
        if truth.line_of_sight(nodes[a : a + 1], towards[b, a][None])[0]
    ]
    assert candidates, "micro's first training house has no pair round a wall with an open first metre"
    a, b = candidates[0]
    start, target = Pose(*nodes[a], math.atan2(*(nodes[b] - nodes[a])[::-1])), Pose(*nodes[b], 0.0)
    totals = []
    for env in (geodesic, straight):
        env.start(0, start, target, None)
        totals.append(sum(env.step(int(Action.FORWARD))[1] for _ in range(4)))
    end = straight.pose
    assert (geodesic.pose.x, geodesic.pose.y) == (end.x, end.y)  # both envs drew the same motion noise
    node = truth.lattice.nearest(end.x, end.y)[0]
    assert node != a
    left = math.hypot(end.x - target.x, end.y - target.y)
    to_go = left if truth.visible[node, b] else max(float(truth.table[node, b]), left)
    assert totals[0] == pytest.approx(float(truth.table[a, b]) - to_go, abs=1e-5)
    assert totals[1] == pytest.approx(apart[a, b] - left, abs=1e-5)
    assert abs(totals[0] - totals[1]) > 0.1


def test_a_step_that_meets_an_obstacle_costs_the_collision_cost(micro_trained):
    root = micro_trained["root"]
    costly, free = _reward_env(root, ["training.c.actor_critic.collision_cost=0.5"]), _reward_env(root, [])
    costly.reset(seed=11), free.reset(seed=11)
    actions = np.random.default_rng(0).choice(3, size=300, p=[0.8, 0.1, 0.1])
    differences, met, episode = [], [], []
    for action in actions:
        *_, costly_info = outcome = costly.step(int(action))
        free_outcome = free.step(int(action))
        differences.append(free_outcome[1] - outcome[1])
        met.append(costly_info["collided"])
        episode.append(costly_info["collided"])
        if outcome[2] or outcome[3]:
            assert sum(episode) == costly.collisions  # the flags are the world's own collision count
            costly.reset(), free.reset()
            episode = []
    assert 0 < sum(met) < len(met)  # some steps met an obstacle, others did not
    assert np.allclose(differences, 0.5 * np.array(met), atol=1e-9)


def test_the_last_leg_is_driven_by_the_controller_trained_without_the_hint(micro, micro_world):
    context = HouseContext.open(micro, micro_world["root"], micro_world["houses"][0], with_pixels=False)
    try:
        nodes = context.truth.lattice.positions
        topo = chain_map(nodes, 2)
        hinted, unhinted = RecordingController(Action.LEFT), RecordingController(Action.LEFT)
        navigator = PTMNavigator(
            topo,
            _ScriptedLocalization([1, 0]),
            context.oracle_rotation(),
            hinted,
            reach_threshold=0.5,
            last_leg=unhinted,
        )
        world = context.world(0)
        start = world.reset(Pose(*nodes[0], 0.0))
        navigator.run(world, start, world.observe_at(Pose(*nodes[-1], 0.0)), budget=6)
        assert len(hinted.hints) == 1 and hinted.hints[0] is not None  # the leg to vertex 1, with its hint
        assert len(unhinted.hints) == 5 and all(hint is None for hint in unhinted.hints)
    finally:
        context.close()


class _ScriptedLocalization:
    """Localization picks the scripted vertex; the target check always says reached."""

    def __init__(self, winners):
        self.winners = list(winners)

    def scores(self, query, candidates):
        if len(candidates) == 1:
            return np.ones(1)
        winner = self.winners.pop(0)
        return np.array([1.0 if index == winner else 0.0 for index in range(len(candidates))])


def test_the_probes_replace_the_input_they_name(micro_learned, micro_trained):
    root = micro_trained["root"]
    names, houses = control_houses(micro_learned, root, "test")
    pairs = probe_pairs(micro_learned, houses, names, 4)
    assert {pair.distance_m for pair in pairs} <= set(DISTANCES_M) and len(pairs) > 4
    seen: dict[str, list[np.ndarray]] = {}
    rows: dict[str, list[tuple[Observation, Observation]]] = {}  # what the sighted probes' L, R and locator read

    def recorder(name):
        def act(envs, observations):
            seen.setdefault(name, []).append(observations[0].copy())
            rows.setdefault(name, []).append(envs[0].observations())
            return [int(Action.LEFT)] * len(envs)

        return act

    chosen = pairs[-1:]  # the farthest class: the task outlasts a few turns
    for name, replace in (("own", None), ("target", "target"), ("view", "view")):
        turned = run_probe(micro_learned, houses, chosen, recorder(name), True, replace)
        # turning in place never meets an obstacle, and a 5 m target is never reached by it: the whole budget
        assert turned.collided.tolist() == [0] and turned.steps.tolist() == [micro_learned.training.c.budget_steps]
    half = (len(seen["own"][0]) - 3) // 2
    own, target, view = (np.stack(seen[name]) for name in ("own", "target", "view"))
    assert len(own) > 2
    assert not np.allclose(own[0, :half], own[-1, :half])  # turning changes what C sees ...
    assert np.allclose(view[:, :half], view[0, :half])  # ... unless its view is frozen
    assert np.allclose(view[:, half:], own[:, half:])  # the target and the hint stay
    assert not np.allclose(target[0, half : 2 * half], own[0, half : 2 * half])  # another place's panorama
    assert np.allclose(target[:, :half], own[:, :half]) and np.allclose(target[:, -3:], own[:, -3:])
    table = houses[chosen[0].house].table
    start = houses[chosen[0].house].tracks[chosen[0].sequence].pose(chosen[0].start)
    at_start = table.row(start.x, start.y, start.theta)
    own_rows, target_rows, view_rows = (rows[name] for name in ("own", "target", "view"))
    assert np.array_equal(own_rows[0][0].embedding, at_start) and not np.array_equal(
        own_rows[-1][0].embedding, at_start
    )
    assert all(np.array_equal(current.embedding, at_start) for current, _ in view_rows)  # the frozen view's row
    assert all(a.true_pose == b.true_pose for (a, _), (b, _) in zip(view_rows, own_rows))  # the agent still turns
    assert all(np.array_equal(a.embedding, b.embedding) for (_, a), (_, b) in zip(view_rows, own_rows))
    assert not np.array_equal(target_rows[0][1].embedding, own_rows[0][1].embedding)  # the shown place's row
    assert all(target is own_rows[0][1] for _, target in own_rows)  # one target object a task: the caches hold it
    shown = target_rows[0][1].true_pose
    assert np.array_equal(target_rows[0][1].embedding, table.row(shown.x, shown.y, shown.theta))


def test_the_probes_count_the_steps_that_met_an_obstacle(micro_learned, micro_trained):
    names, houses = control_houses(micro_learned, micro_trained["root"], "test")
    far = [pair for pair in probe_pairs(micro_learned, houses, names, 4) if pair.distance_m == max(DISTANCES_M)]
    poses: dict[int, list[Pose]] = {}

    def forward(envs, observations):
        for env in envs:
            poses.setdefault(id(env), []).append(env.pose)
        return [int(Action.FORWARD)] * len(envs)

    pushed = run_probe(micro_learned, houses, far, forward, True)
    # by hand: a free forward step moves 0.25 m give or take the actuation noise (0.03 m), so one that moves
    # less than 0.05 m met an obstacle; 30 steps of 0.25 m outrun any free straight line of a micro house
    stalled = sum(
        int(np.sum(np.hypot(*np.diff([[p.x, p.y] for p in trace], axis=0).T) < 0.05)) for trace in poses.values()
    )
    assert stalled > 0
    assert stalled <= pushed.collided.sum() <= pushed.steps.sum()
    assert pushed.collisions_per_step(np.ones(len(far), bool)) == pushed.collided.sum() / pushed.steps.sum()
    assert pushed.collisions_per_step(np.zeros(len(far), bool)) is None


def test_c_vision_prints_every_probe_by_distance_and_the_expert_beats_random_actions(micro_learned, micro_trained):
    result = vision_diagnosis(micro_learned, micro_trained["root"], per_distance=6)
    for probe in (
        "c",
        "c_random_target",
        "c_frozen_view",
        "blind",
        "expert",
        "teacher",
        "random",
        "expert_at_node",
        "teacher_at_node",
        "nohint_c",
        "nohint_c_random_target",
        "nohint_c_frozen_view",
        "sptm_c",
        "sptm_c_random_target",
        "sptm_c_frozen_view",
        "sighted_c",
        "sighted_c_random_target",
        "sighted_c_frozen_view",
    ):
        assert {"0.5", "1", "3", "5"} <= set(result[probe])
    assert result["expert"]["1"] > result["random"]["1"] + 20  # the full-map expert against coin flips
    low, high = result["c"]["1_interval"]
    assert low <= result["c"]["1"] <= high
    assert result["expert"]["3_collisions_per_step"] < result["blind"]["3_collisions_per_step"]  # the map shows walls


class _RowsOf:
    """An env stand-in: the sighted policy asks it only for its two observations."""

    def __init__(self, x):
        self.x = x

    def observations(self):
        return Observation(None, Pose(self.x, 0.0, 0.0)), Observation(None, Pose(self.x + 1.0, 0.0, 0.0))


class _PlacesBeyond:
    """A placer that places the target 1 m to the left wherever the agent stands beyond x = 0.5."""

    def placed(self, current, target):
        return PoseHint(math.pi / 2, 1.0) if current.true_pose.x > 0.5 else None


def test_the_sighted_probe_hands_c_the_fix_s_placement_as_its_hint_and_the_rest_to_c_without_delta_p():
    from ptm.experiments.control_probes import sighted_policy

    handed: dict[str, tuple[list, np.ndarray]] = {}

    def recording(name, action):
        def act(envs, observations):
            handed[name] = (envs, observations.copy())
            return [action] * len(envs)

        return act

    envs = [_RowsOf(x) for x in (0.0, 1.0, 0.2, 2.0)]
    observations = np.arange(4 * 7, dtype=np.float32).reshape(4, 7)  # 4 features of views, then the hint's 3
    policy = sighted_policy(recording("c", int(Action.LEFT)), recording("nohint", int(Action.RIGHT)), _PlacesBeyond())
    assert policy(envs, observations) == [int(Action.RIGHT), int(Action.LEFT), int(Action.RIGHT), int(Action.LEFT)]
    hinted_envs, hinted = handed["c"]
    assert [env.x for env in hinted_envs] == [1.0, 2.0] and [env.x for env in handed["nohint"][0]] == [0.0, 0.2]
    assert np.array_equal(hinted[:, :4], observations[[1, 3], :4])  # the views as the probe shows them
    assert np.allclose(hinted[:, 4:], [[0.0, 1.0, 1.0]] * 2, atol=1e-7)  # cos, sin of the bearing; the distance
    assert np.array_equal(handed["nohint"][1], observations[[0, 2]])
    handed.clear()
    nothing = sighted_policy(recording("c", int(Action.LEFT)), recording("nohint", int(Action.RIGHT)), None)
    assert nothing(envs, observations) == [int(Action.RIGHT)] * 4 and list(handed) == ["nohint"]


def test_without_the_visual_fix_the_sighted_probes_are_c_without_delta_p(micro_learned, micro_trained):
    params = load_params(REPO / "params.yaml", "micro", ["nav.fix.enabled=false"])
    names = split_houses(micro_trained["root"], "test")
    probes = ("nohint_c", "sighted_c", "nohint_c_random_target", "sighted_c_random_target")
    outcomes = probe_outcomes(params, micro_trained["root"], names, probes, per_distance=4)
    for probe in ("c", "c_random_target"):
        for field in ("reached", "steps", "collided"):
            ran = [getattr(outcomes.runs[f"{family}_{probe}"], field) for family in ("nohint", "sighted")]
            assert np.array_equal(*ran), (probe, field)


def test_a_probe_s_interval_is_the_bootstrap_over_its_pairs_at_that_distance():
    # 400 pairs at 1 m over two houses, 200 each, with 50 % and 90 % reached; 100 pairs at 3 m, all reached. By
    # hand (normal approximation of a stratified mean): 70 %, standard error 100 * sqrt(0.25 / 200 + 0.09 / 200)
    # / 2 = 2.06 points, so the 95 % interval is about 70 +- 4.0; at 3 m every resample reaches 100 %
    pairs = [ProbePair(house, 0, n, n + 1, 1.0) for house in (0, 1) for n in range(200)]
    pairs += [ProbePair(0, 0, n, n + 1, 3.0) for n in range(100)]
    reached = np.array([n % 2 == 0 for n in range(200)] + [n % 10 != 0 for n in range(200)] + [True] * 100)
    run = ProbeRun(reached, np.ones(len(pairs), dtype=np.int64), np.zeros(len(pairs), dtype=np.int64))
    outcomes = ProbeOutcomes(["a", "b"], pairs, np.ones(len(pairs), dtype=bool), {"c": run})
    summary = summarize(outcomes, "c")
    low, high = summary["1_interval"]
    assert summary["1"] == 70.0 and summary["1_pairs"] == 400
    assert 65.0 < low < 67.0 and 73.0 < high < 75.0
    assert summary["3_interval"] == [100.0, 100.0] and summary["0.5_interval"] is None


def test_c_imitated_on_micro_reaches_near_targets_more_often_than_random_actions(micro_trained, tmp_path):
    # micro's imitation runs a few dozen updates a round; acting on its batch norms' lagging running averages,
    # that C always turned (0 and 1 % at 1 m on two micro worlds, random actions 47) until each round
    # re-estimated them (ptm.learn.norms: 84 and 78 %). Imitation alone, because micro's 20 actor-critic
    # updates can collapse C's policy whatever it starts from (entropy 0.008 after them on one micro world)
    root = tmp_path / "data"
    shutil.copytree(micro_trained["root"], root)
    params = load_params(REPO / "params.yaml", "micro", ["training.c.actor_critic.updates=0"])
    train(params, root, "c")
    result = vision_diagnosis(params, root, probes=("c", "random"), per_distance=100)
    assert result["c"]["1_pairs"] >= 60
    assert result["c"]["1"] >= result["random"]["1"] + 20


def test_c_acts_on_the_control_head_as_its_torch_module_does(micro_learned, micro_trained):
    from ptm.models.learned import LearnedController

    root = micro_trained["root"]
    module = load_weights(weights_path(root, "c"), "c", PairModule).eval()
    assert module.hparams.control and module.hparams.views == micro_learned.networks.c_directions
    names, houses = control_houses(micro_learned, root, "test")
    controller = LearnedController(module)
    table, track = houses[0].table, houses[0].tracks[0]
    env = LocalControlEnv(micro_learned, houses, True, seed=0)
    rng = np.random.default_rng(11)
    for start, end in rng.integers(len(track), size=(20, 2)):
        here, there = track.pose(int(start)), track.pose(int(end))
        observation = torch.from_numpy(env.start(0, here, there, track.odometry_between(int(start), int(end))))[None]
        views, hint = observation[:, :-3].reshape(1, 2 * env.directions, -1), observation[:, -3:]
        with torch.no_grad():
            expected = module(views, hint)[0, :3].double().numpy()  # the torch module on the env's observation
        logits = controller.logits(
            Observation(None, here, table.row(here.x, here.y, here.theta)),
            Observation(None, there, table.row(there.x, there.y, there.theta)),
            env.hint,
        )
        assert np.allclose(logits, expected, atol=1e-4), (logits, expected)


def test_imitation_keeps_each_round_so_a_resumed_run_reads_it_back(micro_learned, micro_trained, tmp_path):
    from ptm.learn.imitation import DrivenHouses, ImitationData
    from ptm.learn.views import CachedViews

    root = micro_trained["root"]
    _, houses = control_houses(micro_learned, root, "train", with_truths=True)
    policy = load_weights(weights_path(root, "c"), "c", PairModule)
    envs = [LocalControlEnv(micro_learned, houses, True, seed=seed) for seed in range(4)]
    source = CachedViews([house.table for house in houses])
    first = ImitationData(policy, DrivenHouses(envs, source), _imitation(64), 16, tmp_path / "rounds")
    first.train_dataloader()
    assert (tmp_path / "rounds" / "round-000.npz").is_file() and len(first.samples) == 64
    resumed = ImitationData(
        policy, DrivenHouses([], source), _imitation(64), 16, tmp_path / "rounds"
    )  # no envs: it cannot collect
    resumed.train_dataloader()
    assert np.array_equal(resumed.samples.requests, first.samples.requests)
    assert np.array_equal(resumed.samples.labels, first.samples.labels)
    assert np.allclose(resumed.samples.extra, first.samples.extra)


def test_the_norms_re_estimate_serves_the_round_s_labels_shuffled_and_draws_nothing_from_torch_s_generator(
    micro_learned, micro_trained, tmp_path
):
    from ptm.learn.imitation import DrivenHouses, ImitationData
    from ptm.learn.views import CachedViews

    root = micro_trained["root"]
    _, houses = control_houses(micro_learned, root, "train", with_truths=True)
    policy = load_weights(weights_path(root, "c"), "c", PairModule)
    envs = [LocalControlEnv(micro_learned, houses, True, seed=seed) for seed in range(4)]
    data = ImitationData(
        policy, DrivenHouses(envs, CachedViews([house.table for house in houses])), _imitation(72), 16, tmp_path / "r"
    )
    data.train_dataloader()
    torch.manual_seed(5)
    state = torch.get_rng_state()
    hints = torch.cat([batch["extra"] for batch in data.norm_batches()]).numpy()
    assert torch.equal(torch.get_rng_state(), state)  # the actor-critic's next draw is where it was
    # 64 of the 72 stored labels (a step that went nowhere repeats its state's hint), out of their order
    stored = Counter(map(tuple, data.samples.extra.tolist()))
    served = Counter(map(tuple, hints.tolist()))
    assert sum(served.values()) == 64 and not served - stored
    assert not np.array_equal(hints, data.samples.extra[:64])  # shuffled: consecutive steps would share a batch


def test_dagger_round_r_lets_the_teacher_drive_with_probability_mix_to_the_r(micro_learned, micro_trained, tmp_path):
    from ptm.learn.imitation import DrivenHouses, ImitationData, collect_round
    from ptm.learn.views import CachedViews

    root = micro_trained["root"]
    _, houses = control_houses(micro_learned, root, "train", with_truths=True)
    policy = load_weights(weights_path(root, "c"), "c", PairModule)
    source = CachedViews([house.table for house in houses])

    def envs():
        return [LocalControlEnv(micro_learned, houses, True, seed=seed) for seed in range(4)]

    data = ImitationData(policy, DrivenHouses(envs(), source), _imitation(64), 16, tmp_path / "rounds", seed=3)
    data.train_dataloader()
    data.train_dataloader()  # rounds 0 and 1
    for number, share in ((0, 1.0), (1, 0.5)):  # 0.5 ** 0 and 0.5 ** 1
        expected = collect_round(policy, envs(), 64, share, 3 * 7919 + number)
        assert np.array_equal(data.rounds[number].requests, expected.requests), number
    teacher_only = collect_round(policy, envs(), 64, 1.0, 3 * 7919 + 1)
    assert not np.array_equal(data.rounds[1].requests, teacher_only.requests)  # C drove some of round 1's steps


def test_held_out_agreement_is_c_s_match_with_its_teacher_on_the_validation_house_c_drove(
    micro_learned, micro_trained, tmp_path
):
    import pytorch_lightning as pl

    from ptm.io import read_npz
    from ptm.learn.imitation import SAMPLE_ARRAYS, DrivenHouses, ImitationData, collect_round
    from ptm.learn.views import CachedViews

    root = micro_trained["root"]
    _, houses = control_houses(micro_learned, root, "train", with_truths=True)
    _, held_out = control_houses(micro_learned, root, "val", with_truths=True)
    policy = load_weights(weights_path(root, "c"), "c", PairModule).train()
    envs = [LocalControlEnv(micro_learned, houses, True, seed=seed) for seed in range(4)]
    validation_envs = [LocalControlEnv(micro_learned, held_out, True, seed=seed) for seed in range(4)]
    data = ImitationData(
        policy,
        DrivenHouses(envs, CachedViews([house.table for house in houses])),
        _imitation(64, epochs=2, validation_steps=48),
        16,
        tmp_path / "rounds",
        validation=DrivenHouses(validation_envs, CachedViews([house.table for house in held_out])),
    )
    trainer = pl.Trainer(
        max_epochs=4,
        reload_dataloaders_every_n_epochs=2,
        check_val_every_n_epoch=2,
        num_sanity_val_steps=0,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
    )
    trainer.fit(policy, datamodule=data)
    kept = sorted(path.name for path in (tmp_path / "rounds").glob("validation-*.npz"))
    assert kept == ["validation-000.npz", "validation-001.npz"]  # one held-out round after each round's training
    last = read_npz(tmp_path / "rounds" / "validation-001.npz", SAMPLE_ARRAYS)
    assert len(last["labels"]) == 48
    valid = held_out[0].table.embeddings.shape[0]
    assert last["requests"][..., 1].max() < valid  # nodes of the validation house's lattice
    policy.eval()
    views = CachedViews([house.table for house in held_out]).gather(last["requests"])
    with torch.no_grad():
        chosen = policy(views, torch.from_numpy(last["extra"]))[:, :3].argmax(1).numpy()
    assert abs(float(trainer.callback_metrics["val_accuracy"]) - float(np.mean(chosen == last["labels"]))) < 1e-6

    # the last held-out round was collected after all training, so the final C driving alone repeats it
    def fresh():
        return [LocalControlEnv(micro_learned, held_out, True, seed=seed) for seed in range(4)]

    alone = collect_round(policy, fresh(), 48, 0.0, 104729 + 1)
    assert np.array_equal(alone.requests, last["requests"]) and np.array_equal(alone.labels, last["labels"])
    assert not np.array_equal(collect_round(policy, fresh(), 48, 1.0, 104729 + 1).requests, last["requests"])


def test_c_reads_each_direction_s_free_distances_through_one_shared_layer():
    rng = np.random.default_rng(4)
    a, b, hint = rng.normal(size=(2, 8, 5)), rng.normal(size=(2, 8, 5)), rng.normal(size=(2, 3))
    head = ControlHead(8, 5, 4, extra=3, hidden=16, raw=False, depth_bins=2)
    weight, bias = head.depth.weight.detach().numpy(), head.depth.bias.detach().numpy()
    features = head.features(*(torch.tensor(x, dtype=torch.float32) for x in (a, b, hint))).detach().numpy()
    expected = np.array([[a[n, i] @ weight[k] + bias[k] for i in range(8) for k in range(2)] for n in range(2)])
    assert features.shape == (2, 64 + 16 + 3)
    assert np.allclose(features[:, 64:80], expected, atol=1e-5)  # after the cosines, before the hint
    assert np.allclose(features[:, -3:], hint, atol=1e-6)


def test_c_s_depth_loss_adds_the_weighted_squared_error_of_its_free_distances():
    torch.manual_seed(0)
    module = PairModule(
        PairSpec("c", 4, 6, 16, 4, pose=True, control=True, raw_views=False, depth=0.5, depth_bins=3)
    ).eval()
    rng = np.random.default_rng(5)
    batch = {
        "views": torch.tensor(rng.normal(size=(5, 8, 6)), dtype=torch.float32),
        "extra": torch.tensor(rng.normal(size=(5, 3)), dtype=torch.float32),
        "label": torch.tensor([0, 1, 2, 1, 0]),
        "round": torch.zeros(5, dtype=torch.long),
        "depth": torch.tensor(rng.normal(size=(5, 4, 3)), dtype=torch.float32),
    }
    with torch.no_grad():
        logits = module(batch["views"], batch["extra"])[:, :3].numpy()
        predicted = (batch["views"][:, :4] @ module.head.depth.weight.T + module.head.depth.bias).numpy()
        loss = float(module._step(batch, "val"))
    shifted = logits - logits.max(1, keepdims=True)
    cross_entropy = float(np.mean(np.log(np.exp(shifted).sum(1)) - shifted[np.arange(5), batch["label"].numpy()]))
    squared = float(np.mean((predicted - batch["depth"].numpy()) ** 2))
    assert abs(loss - (cross_entropy + 0.5 * squared)) < 1e-5


def test_the_teacher_probe_credits_the_input_that_decides_the_action_and_only_it():
    from ptm.diagnose.c_teacher import agreement

    rng = np.random.default_rng(5)
    hint, free = rng.normal(size=(2, 4000, 3)), rng.normal(size=(2, 4000, 8))

    def rule(hint_rows: np.ndarray, free_rows: np.ndarray) -> np.ndarray:
        """Forward while the way ahead is free, else turn to the hint's side."""
        return np.where(free_rows[:, 0] > 0, 0, np.where(hint_rows[:, 1] > 0, 1, 2))

    labels = [rule(hint[i], free[i]) for i in range(2)]
    both = agreement(np.hstack([hint[0], free[0]]), labels[0], np.hstack([hint[1], free[1]]), labels[1], 0)
    blind = agreement(hint[0], labels[0], hint[1], labels[1], 0)
    assert both > 0.95
    assert 0.4 < blind < 0.6  # half the rows go forward whatever the hint: the hint alone gets half right


def test_the_teacher_probe_reads_each_direction_with_one_shared_reader():
    from ptm.diagnose.c_teacher import fit_reader, r_squared, read_distances

    rng = np.random.default_rng(6)
    weights = rng.normal(size=(5, 2))
    embeddings = rng.normal(size=(2, 300, 4, 5))
    free = (embeddings @ weights).reshape(2, 300, 8)  # each direction's two distances, directions side by side
    reader = fit_reader(embeddings[0], free[0], 0)
    assert np.allclose(read_distances(reader, embeddings[1]), free[1], atol=0.05)
    assert r_squared(read_distances(reader, embeddings[1]), free[1]) > 0.99
    assert abs(r_squared(np.full_like(free[1], free[1].mean()), free[1])) < 1e-9  # the mean explains nothing


def test_c_teacher_scores_every_input_on_states_held_out_on_the_validation_house(micro_learned, micro_trained):
    from ptm.diagnose.c_teacher import teacher_diagnosis

    result = teacher_diagnosis(micro_learned, micro_trained["root"])
    training = micro_learned.training
    assert result["states"] == {"train": 4 * training.c.imitation.steps, "held_out": 608}  # 3 x 200, 16 envs a step
    for name in ("hint", "hint_free_distances", "hint_read_distances", "c", "majority"):
        assert 0.0 <= result[name] <= 1.0
    assert result["majority"] >= 1 / 3
    assert result["reader_r2"]["train"] > 0.0


def test_probes_shared_out_to_workers_give_the_outcomes_of_one_process(micro_learned, micro_trained):
    probes = ("c", "c_random_target", "blind")
    names = split_houses(micro_trained["root"], "test")
    alone = probe_outcomes(micro_learned, micro_trained["root"], names, probes, per_distance=3)
    shared = probe_outcomes(micro_learned, micro_trained["root"], names, probes, per_distance=3, workers=2)
    assert list(shared.runs) == list(probes) and shared.pairs == alone.pairs
    for probe in probes:
        for field in ("reached", "steps", "collided"):
            assert np.array_equal(getattr(shared.runs[probe], field), getattr(alone.runs[probe], field)), (probe, field)
    assert not np.array_equal(alone.runs["c_random_target"].steps, alone.runs["blind"].steps)  # the probes differ


def test_the_expert_probe_judges_a_blocked_step_by_the_env_that_took_it(micro, micro_world):
    from ptm.data.truth import load_truths
    from ptm.experiments.control_probes import ExpertPolicy
    from ptm.learn.embeddings import EmbeddingTable

    name = micro_world["houses"][0]
    truths = load_truths(micro, micro_world["root"], [name])
    lattice = truths[0].lattice
    tables = {name: EmbeddingTable(lattice, np.zeros((len(lattice), micro.networks.heading_bins, 4), np.float16))}
    houses = open_control_houses(micro, micro_world["root"], [name], tables, truths)
    try:
        policy, nodes = ExpertPolicy(micro, truths), lattice.positions
        starts = []
        for i, j in ((i, j) for i in range(len(nodes)) for j in range(len(nodes)) if i != j):
            here = Pose(*nodes[i], math.atan2(*(nodes[j] - nodes[i])[::-1]))  # facing a node in sight
            env = LocalControlEnv(micro, houses, False, seed=len(starts))
            env.start(0, here, Pose(*nodes[j], 0.0), None)
            apart = not starts or starts[0].pose.distance(here) > 0.1  # the two start at different nodes
            if apart and np.hypot(*(nodes[j] - nodes[i])) > 0.8 and policy([env], np.zeros((1, 1))) == [0]:
                starts.append(env)
                if len(starts) == 2:
                    break
        first, second = starts
        policy = ExpertPolicy(micro, truths)  # one that has not seen them act
        assert policy([first, second], np.zeros((2, 1))) == [int(Action.FORWARD)] * 2  # neither has stepped yet
        # the first has reached its target and left the batch; the second's forward step went nowhere: blocked
        assert policy([second], np.zeros((1, 1))) != [int(Action.FORWARD)]
    finally:
        for house in houses:
            house.scene.close()


def _four_envs(params, root, houses):
    """Four environments on micro's training houses: in this process, and the same four over two workers."""
    from ptm.learn.env_group import ControlEnvs, EnvGroup

    local = [LocalControlEnv(params, houses, True, seed=seed) for seed in range(4)]
    return local, EnvGroup.started(ControlEnvs(params, root, "train", True, (0, 1, 2, 3)), houses, 2)


def test_imitation_over_two_env_workers_labels_what_it_labels_in_one_process(micro_learned, micro_trained):
    from ptm.learn.imitation import collect_round

    root = micro_trained["root"]
    _, houses = control_houses(micro_learned, root, "train", with_truths=True)
    policy = load_weights(weights_path(root, "c"), "c", PairModule)
    local, group = _four_envs(micro_learned, root, houses)
    with group:
        assert len(group) == 4 and (group.bins, group.directions) == (local[0].houses[0].table.bins, 8)
        for share in (1.0, 0.5):  # the teacher alone, then C driving about half the steps
            alone, shared = (collect_round(policy, envs, 60, share, seed=11) for envs in (local, group))
            assert np.array_equal(alone.requests, shared.requests)
            assert np.array_equal(alone.labels, shared.labels) and np.array_equal(alone.extra, shared.extra)
    assert len(set(alone.labels.tolist())) > 1  # the teacher chose more than one action


def test_actor_critic_rollouts_over_two_env_workers_are_one_process_s(micro_trained):
    root = micro_trained["root"]
    params = load_params(REPO / "params.yaml", "micro", ["training.c.budget_steps=5"])  # tasks end within a rollout
    _, houses = control_houses(params, root, "train", with_truths=True)
    local, group = _four_envs(params, root, houses)
    rollouts = []
    with group:
        for envs in (local, group):
            policy = load_weights(weights_path(root, "c"), "c", PairModule)
            module = ActorCriticModule(policy, envs, _schedule(params, 1, 6, gamma=0.9, entropy=0.0), 1e-3, seed=3)
            torch.manual_seed(0)
            rollouts.append((module._rollout(), module._rollout(), module._finished))
    (first, second, finished), (first_shared, second_shared, finished_shared) = rollouts
    for alone, shared in zip(first + second, first_shared + second_shared):
        assert torch.equal(alone, shared)
    assert finished == finished_shared and len(finished) >= 4  # every task ended (and restarted) in 12 steps
    for house in houses:
        house.scene.close()


def _live_grandchildren() -> set[int]:
    """This process's live descendants below its own children: the workers a fork server started for it."""
    import psutil

    me = psutil.Process()
    below = set(me.children(recursive=True)) - set(me.children())
    return {process.pid for process in below if process.status() != psutil.STATUS_ZOMBIE}


def test_an_env_worker_s_error_reaches_the_training_with_its_traceback_and_no_worker_outlives_it(
    micro_learned, micro_trained
):
    from ptm.learn.env_group import EnvWorkerError, restarted

    root = micro_trained["root"]
    _, houses = control_houses(micro_learned, root, "train", with_truths=True)
    before = _live_grandchildren()
    local, group = _four_envs(micro_learned, root, houses)
    assert len(_live_grandchildren() - before) == 2
    with group:
        group.apply(restarted, [(seed,) for seed in range(4)])
        with pytest.raises(EnvWorkerError, match="is not a valid Action"):
            group.apply(LocalControlEnv.step, [(0,), (0,), (0,), (7,)])  # three actions: 0, 1, 2
        stepped = group.apply(LocalControlEnv.step, [(0,)] * 4)  # the next answers, none left from the failed call
    for seed, env in enumerate(local):  # the same calls in this process: env 3's failed step changed nothing
        env.reset(seed=seed)
        if seed < 3:
            env.step(0)
        assert np.array_equal(env.step(0)[0], stepped[seed][0])
    assert not _live_grandchildren() - before
    for house in houses:
        house.scene.close()
