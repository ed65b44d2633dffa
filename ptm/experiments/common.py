"""What the evaluators share: houses opened once, maps built once per setting, episodes fixed.

Houses are independent: with `workers` > 1 each house runs in a worker process of its own (`per_house`),
and the rows come back in house order, the same rows as one process gives.

Maps of the shorter exploration lengths are snapshots of one incremental PTM build (PTM) or builds on
the sequence's prefix (SPTM), so every length sees the same first steps. Components are the ones
params select (`components: oracle | learned`, ptm.experiments.factory); every table records them in `components`.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from ptm.config import Params, Thresholds
from ptm.data.observations import Step
from ptm.errors import InputError
from ptm.experiments.context import HouseContext
from ptm.experiments.factory import LearnedComponents, OracleComponents, components_label, make_components
from ptm.experiments.spec import MethodSpec
from ptm.io import read_json
from ptm.memory.graph import TopoMap
from ptm.memory.ptm_builder import PTMBuilder
from ptm.memory.sptm_builder import SPTMBuilder
from ptm.nav.episodes import EpisodeSpec, sample_episodes
from ptm.nav.navigators import PTMNavigator, SPTMNavigator
from ptm.parallel import STEP_THREADS, CountQueue, pool_results, threads_per_worker, worker_updates
from ptm.progress import bar
from ptm.sim.camera import ViewCutter
from ptm.sim.house import split_houses


def scene_houses(data_dir: Path, scenes: str | list[str]) -> list[str]:
    """An experiment's houses: a split's, or the ones it names (generated houses or imported meshes)."""
    if isinstance(scenes, str):
        return split_houses(data_dir, scenes)
    known = {name for names in read_json(Path(data_dir) / "envs" / "index.json")["splits"].values() for name in names}
    missing = [name for name in scenes if name not in known]
    if missing:
        raise InputError(f"{Path(data_dir) / 'envs' / 'index.json'}: no house {missing[0]!r} (have {sorted(known)})")
    return list(scenes)


def method_thresholds(defaults: Thresholds, method: MethodSpec) -> tuple[float, float | None]:
    """(theta_shortcut, theta_sparsify or None when unsparsified) of a PTM method; `defaults` (the house
    context's `thresholds`) fill what it leaves out."""
    shortcut = method.shortcut if method.shortcut is not None else defaults.shortcut
    if method.unsparsified:
        return shortcut, None
    return shortcut, method.sparsify if method.sparsify is not None else defaults.sparsify


def ptm_builder(
    context: HouseContext,
    shortcut: float,
    sparsify: float | None,
    steps: list[Step] | None = None,
    turned: bool = True,
) -> PTMBuilder:
    """A PTM builder with the house's L and R (without `turned`, L alone: an unsparsified graph whose shortcuts
    carry no rotation) and the params' elimination rule; given the `steps` it will be fed (a list from
    `context.steps`), it reads and fills their L and R matrices, shared by every build over them."""
    memory = context.params.memory
    shared: dict[str, Any] = {}
    if steps is not None:
        tables = context.pair_tables(steps)
        shared = {"known_scores": tables.scores, "known_turns": tables.turns}
    return PTMBuilder(
        context.reach(),
        context.rotation() if turned else None,
        shortcut,
        sparsify,
        memory.min_gap,
        memory.elimination,
        **shared,
    )


def ptm_snapshots(
    context: HouseContext,
    steps: list[Step],
    shortcut: float,
    sparsify: float | None,
    lengths: list[int],
    turned: bool = True,
) -> dict[int, TopoMap]:
    """PTM maps after each of `lengths` steps, from one incremental build (`turned`: as `ptm_builder`)."""
    builder = ptm_builder(context, shortcut, sparsify, steps, turned)
    snapshots = {}
    for index, step in enumerate(steps[: max(lengths)], start=1):
        builder.add(step)
        if index in lengths:
            snapshots[index] = builder.snapshot()
    return snapshots


def sptm_map(context: HouseContext, steps: list[Step], keep_fraction: float) -> TopoMap:
    """SPTM's graph over `steps` (its own L), built as SPTM's code builds it."""
    memory = context.params.memory
    return SPTMBuilder(
        context.reach(sptm=True),
        memory.sptm.subsampling,
        memory.sptm.shortcuts_per_vertex,
        memory.sptm.min_gap,
        memory.sptm.window,
        keep_fraction,
        ViewCutter(context.params.camera).narrow,
    ).build(steps)


@dataclass
class Evaluation:
    """The test houses of a profile, opened once, with the components params select."""

    params: Params
    data_dir: Path
    scenes: str | list[str] = "test"
    contexts: dict[str, HouseContext] = field(default_factory=dict)
    components: OracleComponents | LearnedComponents | None = None
    progress: bool = False
    workers: int = 1
    updates: CountQueue | None = None  # a worker's queue of finished-unit counts for the parent's progress bar
    sequence: int | None = None  # a worker's share: only this exploration sequence of each house
    _bar: tqdm | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self.names = scene_houses(self.data_dir, self.scenes)

    def expect(self, name: str, per_house: int, unit: str) -> None:
        """Start the evaluation's progress bar: `per_house` units (episodes, queries, ...) in each house."""
        if self._bar is not None:
            self._bar.close()
        self._bar = bar(total=per_house * len(self.names), desc=name, unit=unit, progress=self.progress)

    def advance(self, count: int = 1) -> None:
        """`count` more units done."""
        if self.updates is not None:
            self.updates.put(count)
        if self._bar is not None:
            self._bar.update(count)

    def per_house(self, work: HouseWork, *args: Any, by_sequence: bool = False) -> HouseOutput:
        """The rows (and figures) of `work(evaluation, context, *args)` for every house, in house order.

        With more than one worker, houses run in worker processes (each opens a house and the components
        once); `work` must then be a module-level function and its rows and figures picklable. With
        `by_sequence` (for work that reads a house's sequences through `sequences` and treats each on its
        own), every exploration sequence of every house is a share of its own, so one house keeps two
        workers busy; the rows come back in house, then sequence order either way.
        """
        sequences = range(self.params.explore.sequences_per_house) if by_sequence else [None]
        shares = [(name, sequence) for name in self.names for sequence in sequences]
        workers = min(self.workers, len(shares))
        if workers <= 1:
            return self.house_rows(work, args)
        results = pool_results(
            _share_rows,
            [(self.params, self.data_dir, name, sequence, work, args) for name, sequence in shares],
            workers,
            ["ptm.experiments.common"],
            threads_per_worker(workers),
            self.advance,
            self.params.parallel,
        )
        return joined(results)

    def house_rows(self, work: HouseWork, args: tuple[Any, ...]) -> HouseOutput:
        """`work`'s rows and figures for each of this evaluation's houses, in this process, its networks on
        `STEP_THREADS` threads of BLAS and of OpenMP, torch's (as in a worker: more torch threads made one process's
        episodes twice as slow, and a batched head's product on two BLAS threads three times as slow beside other
        work)."""
        from threadpoolctl import threadpool_limits

        outputs = []
        with threadpool_limits(STEP_THREADS):
            for context in self.houses():
                outputs.append(house_output(work(self, context, *args)))
                context.keep_pair_tables()
        return joined(outputs)

    @property
    def label(self) -> str:
        """Which components produce this evaluation's rows (read from params: nothing is loaded for it)."""
        return components_label(self.params)

    def label_for(self, oracles: Sequence[str]) -> str:
        """`label` for a method that hands the `oracles` roles to the oracles."""
        return components_label(self.params, frozenset(oracles))

    def houses(self) -> Iterator[HouseContext]:
        """Each house of the evaluation, opened on first use (the components are loaded with the first)."""
        for name in self.names:
            if name not in self.contexts:
                self.components = self.components or make_components(self.params, self.data_dir)
                self.contexts[name] = HouseContext.open(
                    self.params, self.data_dir, name, with_pixels=False, components=self.components
                )
            yield self.contexts[name]

    def sequences(self, context: HouseContext) -> Iterator[tuple[int, list[Step]]]:
        """(number, steps) of each exploration sequence of a house (of `sequence` alone in a worker's share)."""
        for number in range(self.params.explore.sequences_per_house):
            if self.sequence is None or number == self.sequence:
                yield number, context.steps(number)

    def episodes(self, context: HouseContext) -> list[EpisodeSpec]:
        """The house's fixed episodes (the same for every method)."""
        rng = np.random.default_rng(
            np.random.SeedSequence(self.params.seed, spawn_key=(31, zlib.crc32(context.name.encode())))
        )
        return sample_episodes(
            context.truth, context.world(0), self.params.nav.episodes_per_house, self.params.nav.goal_distance_m, rng
        )

    def ptm_navigator(
        self,
        context: HouseContext,
        topo: TopoMap,
        reach: float | None = None,
        fix: float | None = None,
        seed: int = 0,
    ) -> PTMNavigator:
        """Section 4.3's agent on `topo` (theta_reach: `reach`, the visual fix's gate: `fix`, else the house
        context's defaults; oracles drawing from `seed`); C without delta p drives the last leg, from the goal
        vertex to the goal observation."""
        nav = self.params.nav
        return PTMNavigator(
            topo,
            context.reach(seed=seed),
            context.rotation(seed),
            context.controller(),
            context.thresholds.reach if reach is None else reach,
            nav.weight,
            nav.mix,
            nav.fall_steps,
            last_leg=context.controller(hint=False),
            fix=context.fix(seed),
            fix_threshold=context.fix_threshold if fix is None else fix,
        )

    def sptm_navigator(
        self,
        context: HouseContext,
        topo: TopoMap,
        reach: float | None = None,
        local: float | None = None,
        seed: int = 0,
    ) -> SPTMNavigator:
        """SPTM's agent on `topo` with SPTM's L and C (s_reach: `reach`, s_local: `local`, else params'; oracles
        drawing from `seed`)."""
        nav = self.params.nav
        return SPTMNavigator(
            topo,
            context.reach(sptm=True, seed=seed),
            context.controller(sptm=True),
            nav.sptm.waypoint_threshold if reach is None else reach,
            nav.sptm.local_threshold if local is None else local,
            nav.sptm.horizon,
            nav.sptm.neighbours,
            seed=self.params.seed,
        )

    def close(self) -> None:
        """Release every house's pybullet client and end the progress bar."""
        for context in self.contexts.values():
            context.close()
        self.contexts.clear()
        if self._bar is not None:
            self._bar.close()


@dataclass
class HouseOutput:
    """What a house's work gives: its rows and, for evaluators that draw them, its figures by file name."""

    rows: list[dict[str, Any]]
    figures: dict[str, Any] = field(default_factory=dict)


def house_output(output: list[dict[str, Any]] | HouseOutput) -> HouseOutput:
    """A house's work's rows as a `HouseOutput` (work that draws nothing returns its rows alone)."""
    return output if isinstance(output, HouseOutput) else HouseOutput(output)


def joined(outputs: list[HouseOutput]) -> HouseOutput:
    """The houses' outputs in order: their rows one after another, their figures together."""
    return HouseOutput(
        [row for output in outputs for row in output.rows],
        {name: figure for output in outputs for name, figure in output.figures.items()},
    )


HouseWork = Callable[..., list[dict[str, Any]] | HouseOutput]
_WORKER: dict[str, Any] = {}


def _share_rows(
    params: Params, data_dir: Path, name: str, sequence: int | None, work: HouseWork, args: tuple[Any, ...]
) -> HouseOutput:
    """One house's (or one of its sequences') rows and figures, in a worker: the components and each house
    are opened once per worker and params and kept for its next shares (the pool's end closes them; a Ray
    worker, which outlives its fan-out, closes them when a share of other params or data comes)."""
    if _WORKER.get("key") != (params, str(data_dir)):
        for stale in _WORKER.get("evaluations", {}).values():
            stale.close()
        _WORKER.clear()
        _WORKER.update(key=(params, str(data_dir)), components=make_components(params, data_dir), evaluations={})
    evaluations = _WORKER["evaluations"]
    if name not in evaluations:
        evaluations[name] = Evaluation(params, data_dir, [name], components=_WORKER["components"])
    evaluation = evaluations[name]
    evaluation.sequence, evaluation.updates = sequence, worker_updates()  # this fan-out's queue
    return evaluation.house_rows(work, args)
