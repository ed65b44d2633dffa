"""Episodes in lockstep (`ptm.models.lockstep`): the same answers as one task after another, fewer products;
and every navigation episode's motion noise its own (`HouseContext.episode_world`)."""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ptm.config import load_params
from ptm.experiments.common import Evaluation
from ptm.experiments.context import HouseContext
from ptm.experiments.methods import method_maps
from ptm.experiments.navigation import GroupSource, _navigator_maker, _run_groups
from ptm.experiments.paper import load_paper
from ptm.experiments.registry import evaluate
from ptm.experiments.spec import load_experiment
from ptm.models.lockstep import in_lockstep, product
from ptm.models.networks import FoldedHead
from ptm.sim.motion import Action

REPO = Path(__file__).resolve().parents[1]


class Doubler:
    """A product that records the rows of every call it computes."""

    def __init__(self) -> None:
        self.calls: list[list[float]] = []

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        self.calls.append(rows[:, 0].tolist())
        return 2.0 * rows


def test_outside_lockstep_a_product_is_computed_at_once():
    doubler = Doubler()
    assert product("x", doubler, np.array([[1.0], [2.0]])).tolist() == [[2.0], [4.0]]
    assert doubler.calls == [[1.0, 2.0]]


def test_tasks_get_their_own_rows_and_each_round_is_one_product_per_key():
    doubler, squares = Doubler(), Doubler()

    def task(start: float, asks: int):
        def run():
            answers = []
            for step in range(asks):
                rows = np.array([[start + step], [start + step + 0.5]])
                answers.append(product("double", doubler, rows)[:, 0].tolist())
                answers.append(product("square", squares, rows)[:, 0].tolist())
            return answers

        return run

    results = in_lockstep([task(0.0, 2), task(10.0, 1), task(20.0, 3)])
    assert results[1] == [[20.0, 21.0], [20.0, 21.0]]  # by hand: 2 x (10, 10.5), twice
    assert results[2][-2:] == [[44.0, 45.0], [44.0, 45.0]]  # its third step, 2 x (22, 22.5)
    # the first round: every task's first rows in task order in one product; later rounds: the tasks still asking
    assert doubler.calls == [
        [0.0, 0.5, 10.0, 10.5, 20.0, 20.5],
        [1.0, 1.5, 21.0, 21.5],
        [22.0, 22.5],
    ]
    assert len(squares.calls) == 3


def test_the_kind_most_tasks_wait_for_goes_first_so_that_tasks_gather():
    calls: list[tuple[str, list[float]]] = []

    def kind(name: str):
        return lambda rows: calls.append((name, rows[:, 0].tolist())) or rows

    def task(value: float, order: str):
        return lambda: [product(name, kind(name), np.array([[value]]))[0, 0] for name in order]

    assert in_lockstep([task(0.0, "ab"), task(1.0, "ba"), task(2.0, "ba")]) == [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]
    # waiting at first: a for task 0, b for tasks 1 and 2; b goes first, then all three meet at a
    assert calls == [("b", [1.0, 2.0]), ("a", [0.0, 1.0, 2.0]), ("b", [0.0])]


def test_a_product_batches_the_rows_of_its_own_cohort_alone():
    doubler = Doubler()

    def task(value: float):
        return lambda: product("double", doubler, np.array([[value]]))[0, 0]

    assert in_lockstep([task(1.0), task(2.0), task(3.0), task(4.0)], cohorts=["a", "b", "a", "b"]) == [2, 4, 6, 8]
    assert doubler.calls == [[1.0, 3.0], [2.0, 4.0]]  # cohort a's rows in task order, then cohort b's


def test_at_most_width_tasks_of_a_cohort_run_at_once_and_the_next_starts_as_one_ends():
    doubler = Doubler()

    def task(value: float, asks: int):
        def run():
            return [product("double", doubler, np.array([[value + step]]))[0, 0] for step in range(asks)]

        return run

    tasks = [task(0.0, 1), task(10.0, 3), task(20.0, 1), task(30.0, 1)]
    assert in_lockstep(tasks, width=2) == [[0.0], [20.0, 22.0, 24.0], [40.0], [60.0]]
    # tasks 0 and 1 first; task 0 ends, task 2 joins task 1; then task 3 joins task 1's last step
    assert doubler.calls == [[0.0, 10.0], [11.0, 20.0], [12.0, 30.0]]


def test_a_task_s_exception_reaches_the_caller():
    def fails():
        product("double", Doubler(), np.ones((1, 1)))
        raise ValueError("episode 3 broke")

    with pytest.raises(ValueError, match="episode 3 broke"):
        in_lockstep([lambda: 1, fails])


def _table(params, root: Path, name: str, methods: tuple[str, ...]) -> pd.DataFrame:
    spec = load_experiment(REPO / "experiments" / f"{name}.yaml")
    spec = spec.model_copy(update={"methods": [spec.method(method) for method in methods]})
    return evaluate(spec, params, root, load_paper(REPO / "reports" / "paper.yaml")).table


def _table1(params, root: Path) -> pd.DataFrame:
    return _table(params, root, "table1", ("sptm", "ptm_sparsify_09"))


def _counted_products(monkeypatch) -> list[int]:
    """Every folded head's products, counted, and their rows (the real products still run)."""
    counts = [0, 0]
    outputs, after_first = FoldedHead._outputs, FoldedHead._after_first

    def counted(method):
        def run(self, rows):
            counts[0] += 1
            counts[1] += len(rows)
            return method(self, rows)

        return run

    monkeypatch.setattr(FoldedHead, "_outputs", counted(outputs))
    monkeypatch.setattr(FoldedHead, "_after_first", counted(after_first))
    return counts


def test_lockstep_navigation_gives_the_rows_of_one_episode_after_another(micro_trained, monkeypatch):
    root = micro_trained["root"]
    counts = _counted_products(monkeypatch)
    tables = {}
    for lockstep in (False, True):
        params = load_params(REPO / "params.yaml", "micro", ["parallel.reuse=false", f"parallel.lockstep={lockstep}"])
        counts[0] = 0
        tables[lockstep] = (_table1(params, root), counts[0])
    (alone, products_alone), (together, products_together) = tables[False], tables[True]
    pd.testing.assert_frame_equal(together, alone)
    assert 0 < alone["success_pct"].mean() < 100  # rows that a change of one episode would move
    # micro: 6 episodes x 3 lengths per method and sequence step side by side; maps cost the same either way
    assert products_together < 0.6 * products_alone, (products_together, products_alone)


def test_a_group_s_episodes_share_what_their_networks_answered(micro_trained, monkeypatch):
    params = load_params(REPO / "params.yaml", "micro", ["parallel.reuse=false"])
    counts = _counted_products(monkeypatch)
    shared = _table1(params, micro_trained["root"]), counts[1]
    counts[1] = 0
    monkeypatch.setattr(HouseContext, "for_group", lambda context: context)  # each navigator its own L, R and fix
    apart = _table1(params, micro_trained["root"]), counts[1]
    pd.testing.assert_frame_equal(shared[0], apart[0])
    # micro: 6 episodes a group; the maps' rows, the same either way, are most of them
    assert shared[1] < 0.95 * apart[1], (shared[1], apart[1])


def test_table4_s_queries_in_lockstep_place_as_one_after_another(micro_trained, monkeypatch):
    counts = _counted_products(monkeypatch)
    tables = {}
    for lockstep in (False, True):
        params = load_params(REPO / "params.yaml", "micro", [f"parallel.lockstep={lockstep}"])
        counts[0] = 0
        tables[lockstep] = (_table(params, micro_trained["root"], "table4", ("sptm", "ptm_cross_2")), counts[0])
    (alone, products_alone), (together, products_together) = tables[False], tables[True]
    columns = ["method", "length", "accuracy_pct", "accuracy_house_pct", "vertices"]
    pd.testing.assert_frame_equal(together[columns], alone[columns])
    assert alone["accuracy_pct"].between(1, 99).all()  # queries placed right and wrong
    assert products_together < 0.2 * products_alone, (products_together, products_alone)


@contextmanager
def _first_sequence(root: Path, overrides: list[str], methods: list, lengths: list[int] | None = None):
    """(evaluation, context, steps, maps, episodes) of the first micro test house's first sequence, the maps of
    `methods` at `lengths` (default: the sequence's whole length) built; the evaluation closed after."""
    params = load_params(REPO / "params.yaml", "micro", overrides)
    evaluation = Evaluation(params, root)
    try:
        context = next(evaluation.houses())
        steps = context.steps(0)
        maps = method_maps(context, steps, methods, lengths or [len(steps)])
        yield evaluation, context, steps, maps, evaluation.episodes(context)
    finally:
        evaluation.close()


def test_a_group_s_rows_do_not_depend_on_the_groups_run_beside_it(micro_trained):
    spec = load_experiment(REPO / "experiments" / "table1.yaml")
    alone, beside = spec.method("ptm_sparsify_09"), spec.method("ptm_sparsify_06")
    lengths = load_params(REPO / "params.yaml", "micro").explore.lengths
    with _first_sequence(micro_trained["root"], ["parallel.reuse=false"], [alone, beside], lengths) as shared:
        evaluation, context, steps, maps, episodes = shared
        source = GroupSource(context, 0, steps, maps, episodes)
        by_itself = _run_groups(evaluation, source, [(alone, lengths[-1])])
        together = _run_groups(evaluation, source, [(beside, length) for length in lengths] + [(alone, lengths[-1])])
    key = (alone.id, lengths[-1])
    assert together[key] == by_itself[key]
    assert together[(beside.id, lengths[-1])]["rows"] != by_itself[key]["rows"]  # another method, other episodes


def test_an_episode_meets_the_same_noise_whatever_ran_before_it(micro_trained):
    method = load_experiment(REPO / "experiments" / "table1.yaml").method("ptm_sparsify_09")
    overrides = ["parallel.reuse=false", "parallel.lockstep=false"]
    with _first_sequence(micro_trained["root"], overrides, [method]) as shared:
        evaluation, context, steps, maps, episodes = shared
        length = len(steps)
        rows = {}
        for name, chosen in (("all", episodes), ("later", episodes[2:])):
            source = GroupSource(context, 0, steps, maps, chosen)
            rows[name] = _run_groups(evaluation, source, [(method, length)])[(method.id, length)]["rows"]
        moved = {}
        for key in ((0, 0), (0, 0), (0, 1), (1, 0)):  # (sequence, episode); the first twice
            world = context.episode_world(*key)
            world.reset(episodes[0].start)
            moved.setdefault(key, []).append([world.step(Action.FORWARD)[1].x for _ in range(3)])
    assert len(rows["later"]) == len(episodes) - 2
    assert rows["later"] == rows["all"][2:]
    assert len({row["path_length_m"] for row in rows["all"]}) > 1  # episodes that moved, differently
    assert moved[(0, 0)][0] == moved[(0, 0)][1]  # an episode's noise is fixed by its sequence and number ...
    assert moved[(0, 1)][0] != moved[(0, 0)][0] and moved[(1, 0)][0] != moved[(0, 0)][0]  # ... and its own


def test_an_episode_s_oracles_draw_from_its_own_seed_and_learned_networks_are_the_group_s(micro_trained):
    ablation = load_experiment(REPO / "experiments" / "ablation.yaml")
    oracle_r, learned = ablation.method("ptm_oracle_r"), ablation.method("ptm")
    with _first_sequence(micro_trained["root"], ["parallel.reuse=false"], [oracle_r, learned]) as shared:
        evaluation, context, steps, maps, episodes = shared
        length = len(steps)
        source = GroupSource(context, 0, steps, maps, episodes)
        make = _navigator_maker(evaluation, source, oracle_r, length)
        first, again, second = make(episodes[0]), make(episodes[0]), make(episodes[1])
        draws = [navigator.rotation.rng.random(4).tolist() for navigator in (first, again, second)]
        fix_draws = [navigator.fix.rotation.rng.random(4).tolist() for navigator in (first, second)]
        grouped = _navigator_maker(evaluation, source, learned, length)
        one, other = grouped(episodes[0]), grouped(episodes[1])
    assert draws[0] == draws[1] and draws[2] != draws[0]  # fixed by the episode, its own for each
    assert fix_draws[0] != draws[0] and fix_draws[1] != draws[2]  # the fix's oracle R draws apart from the navigator's
    assert first.reach is second.reach and first.fix is not second.fix  # learned L shared; a fix with an oracle R not
    assert one.reach is other.reach and one.rotation is other.rotation and one.fix is other.fix
    assert one.controller is not other.controller  # C keeps an episode's state: never shared
