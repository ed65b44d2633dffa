"""Everything an experiment needs about one house: scene, truth, observations and its components.

The components (`ptm.experiments.factory`) decide what observations carry: nothing but the truth for
oracles, panoramas when pixels are asked for, the cached embeddings for learned networks.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TypeVar, cast

import numpy as np

from ptm.config import Params, Thresholds
from ptm.data.ground_truth import GroundTruth
from ptm.data.lattice import build_lattice
from ptm.data.obs_store import ObservationStore
from ptm.data.observations import (
    BlindObserver,
    Observation,
    Observer,
    PanoramaObserver,
    Step,
    load_sequence,
    sequence_steps,
)
from ptm.data.truth import load_truth
from ptm.errors import InputError
from ptm.experiments.factory import HouseInputs, LearnedComponents, OracleComponents, make_components
from ptm.experiments.measures import map_measures
from ptm.experiments.pair_cache import cache_path, fill_from, keep, known_entries, tables_key
from ptm.memory.graph import TopoMap
from ptm.models.components import Controller, Reachability, Rotation, TargetFix
from ptm.models.l_curve import load_curve
from ptm.models.oracles import LCurve, LocalOracleController, OracleReachability, OracleRotation
from ptm.nav.world import NavWorld
from ptm.sim.geometry import Pose
from ptm.sim.house import load_house
from ptm.sim.motion import MotionModel
from ptm.sim.scene import Scene

T = TypeVar("T")


@dataclass(frozen=True)
class PairTables:
    """L (`scores`) and R (`turns`) between the steps of one exploration sequence, by step number; NaN: not asked."""

    scores: np.ndarray
    turns: np.ndarray

    @classmethod
    def empty(cls, steps: int) -> PairTables:
        """Nothing asked yet, for `steps` steps."""
        return cls(np.full((steps, steps), np.nan), np.full((steps, steps), np.nan))

    @property
    def known(self) -> int:
        """How many entries of both matrices have been asked."""
        return known_entries(self.scores) + known_entries(self.turns)


@dataclass
class HouseContext:
    """One test house, opened for experiments."""

    params: Params
    name: str
    scene: Scene
    truth: GroundTruth
    store: ObservationStore | None
    explore_dir: Path
    curves: tuple[LCurve, LCurve]  # oracle L for C with the hint (PTM) and without it (SPTM)
    rooms: list[list[float]]  # room rectangles (x0, y0, x1, y1); none for an imported mesh
    components: OracleComponents | LearnedComponents
    observer: Observer
    pair_cache: Path | None = None  # the data folder whose cache keeps learned L and R (`ptm.experiments.pair_cache`)
    _steps: dict[tuple[int, int | None], list[Step]] = field(default_factory=dict, repr=False)
    _pair_tables: dict[tuple[int, int | None], PairTables] = field(default_factory=dict, repr=False)
    _variants: dict[tuple[frozenset[str], bool], HouseContext] = field(default_factory=dict, repr=False)
    _kept_pairs: dict[tuple[int, int | None], tuple[Path, int]] = field(default_factory=dict, repr=False)
    _handed: dict[tuple[Any, ...], Any] | None = field(default=None, repr=False)  # `for_group`'s components

    @classmethod
    def open(
        cls,
        params: Params,
        data_dir: Path,
        name: str,
        with_pixels: bool = True,
        curves: tuple[LCurve, LCurve] | None = None,
        components: OracleComponents | LearnedComponents | None = None,
    ) -> HouseContext:
        """Load the house, its store (when `with_pixels`), its geodesic tables (`ptm truth`), oracle L's curve
        and the components (default: the ones params select)."""
        envs = Path(data_dir) / "envs"
        spec, grid = load_house(envs, name)
        scene = Scene(spec, envs, params.world.agent_radius_m, params.world.agent_height_m, params.camera.renderer)
        store = ObservationStore.open(Path(data_dir) / "obs" / name) if with_pixels else None
        lattice = store.lattice if store is not None else build_lattice(grid, params.render.lattice_spacing_m)
        components = components or make_components(params, Path(data_dir))
        truth = load_truth(params, data_dir, name, spec, grid, lattice)
        curves = curves or (load_curve(params, Path(data_dir)), load_curve(params, Path(data_dir), hint=False))
        inputs = HouseInputs(name, truth, curves, store)
        if components.kind == "learned":
            observer = components.observer(inputs)
        else:  # oracles need no pixels; pictures of maps still show the panoramas
            observer = PanoramaObserver(store) if store is not None else BlindObserver()
        return cls(
            params,
            name,
            scene,
            truth,
            store,
            Path(data_dir) / "explore",
            curves,
            [room["rect"] for room in spec.get("rooms", [])],
            components,
            observer,
            Path(data_dir) if params.parallel.reuse else None,
        )

    @property
    def thresholds(self) -> Thresholds:
        """theta_shortcut, theta_sparsify and theta_reach where a method leaves them out: the learned L's as
        params give them, the oracle's radii read off its fitted curve."""
        if self.components.l_kind == "learned":
            return self.params.thresholds.learned
        radii, curve = self.params.thresholds.oracle, self.curves[0]
        values = {name: curve.at(getattr(radii, f"{name}_m")) for name in ("shortcut", "sparsify", "reach")}
        at_one = [name for name, value in values.items() if value >= 1.0]
        if at_one:
            raise InputError(
                f"thresholds.oracle.{at_one[0]}_m: the oracle L curve is 1 at "
                f"{getattr(radii, f'{at_one[0]}_m')} m (expected a radius where it falls below 1)"
            )
        return Thresholds(**values)

    def with_oracles(self, roles: frozenset[str] | list[str], l_of_learned_c: bool = False) -> HouseContext:
        """This house with `roles` of its components handed to the oracles (itself when none): the same scene,
        observations and exploration steps, but L and R matrices of its own, since they hold other scores, and
        the oracle L's curves for the C that drives, or for the learned C with `l_of_learned_c`
        (`oracle_l_curves`)."""
        key = (frozenset(roles), l_of_learned_c)
        if key not in self._variants:
            components = self.components.with_oracles(key[0])
            curves = components.oracle_l_curves(self.curves, l_of_learned_c)
            self._variants[key] = (
                self
                if components is self.components and curves == self.curves
                else replace(self, components=components, curves=curves, _pair_tables={}, _variants={}, _kept_pairs={})
            )
        return self._variants[key]

    def observe(self, pose: Pose) -> Observation:
        """What the agent sees at `pose` (as the components need it)."""
        return self.observer.observe(pose)

    def random_observation(self, rng: np.random.Generator) -> Observation:
        """What the agent sees at a random lattice node of the house, facing a random direction."""
        positions = self.truth.lattice.positions
        x, y = positions[int(rng.integers(len(positions)))]
        return self.observe(Pose(float(x), float(y), float(rng.uniform(-np.pi, np.pi))))

    def steps(self, sequence: int, length: int | None = None) -> list[Step]:
        """The first `length` steps of an exploration sequence, with observations (read once, then kept)."""
        key = (sequence, length)
        if key not in self._steps:
            self._steps[key] = sequence_steps(
                load_sequence(self.explore_dir, self.name, sequence), self.observer, length
            )
        return self._steps[key]

    def pair_tables(self, steps: list[Step]) -> PairTables:
        """PTM's L and R between the observations of `steps` by step number (NaN: not asked yet), for steps
        this context gave out: one pair of matrices per step list, which every PTM built over those steps
        reads and fills, since neither network depends on the thresholds (a noisy oracle then draws once per
        pair for all of them). Learned networks' matrices start from what earlier processes kept
        (`pair_cache`; `keep_pair_tables` writes them back). Other steps get matrices of their own."""
        key = next((key for key, kept in self._steps.items() if kept is steps), None)
        if key is None:
            return PairTables.empty(len(steps))
        if key not in self._pair_tables:
            tables = self._pair_tables[key] = PairTables.empty(len(steps))
            name = tables_key(self.reach(), self.rotation(), steps) if self.pair_cache is not None else None
            if name is not None:
                path = cache_path(cast(Path, self.pair_cache), name)
                fill_from(path, tables.scores, tables.turns)
                self._kept_pairs[key] = (path, tables.known)
        return self._pair_tables[key]

    def keep_pair_tables(self) -> None:
        """Write back the learned L and R matrices that gained entries since they were read, this house's and
        its variants'."""
        for key, (path, known) in self._kept_pairs.items():
            tables = self._pair_tables[key]
            if tables.known > known:
                keep(path, tables.scores, tables.turns)
                self._kept_pairs[key] = (path, tables.known)
        for variant in self._variants.values():
            if variant is not self:
                variant.keep_pair_tables()

    @property
    def inputs(self) -> HouseInputs:
        """What the components are built from."""
        return HouseInputs(self.name, self.truth, self.curves, self.store)

    def for_group(self) -> HouseContext:
        """This house handing out one learned L, R and visual fix to every caller, so that the episodes of a group
        share what those networks answered (`ptm.models.memo`). C, and any role played by an oracle, is built anew
        for each caller: an oracle draws from the seed it is given."""
        return replace(self, _handed={})

    def _handing(self, roles: str, key: tuple[Any, ...], build: Callable[[], T]) -> T:
        """`build()`, or with `for_group` and learned `roles` (each letter a role), the one built first for `key`."""
        if self._handed is None or set(roles) & self.components.oracles:
            return build()
        if key not in self._handed:
            self._handed[key] = build()
        return cast(T, self._handed[key])

    def reach(self, sptm: bool = False, seed: int = 0) -> Reachability:
        """The selected L for PTM, or SPTM's (its retrieval network, or the narrow-view oracle); an oracle's noise
        drawn from `seed`."""
        return self._handing("l", ("reach", sptm), lambda: self.components.reach(self.inputs, sptm, seed))

    def rotation(self, seed: int = 0) -> Rotation:
        """The selected R (an oracle's random angles drawn from `seed`)."""
        return self._handing("r", ("rotation",), lambda: self.components.rotation(self.inputs, seed))

    def controller(self, sptm: bool = False, hint: bool = True) -> Controller:
        """The selected C for PTM (without delta p: `hint=False`), or SPTM's (its locomotion network, or the
        narrow-view oracle)."""
        return self.components.controller(self.inputs, sptm, hint)

    def fix(self, seed: int = 0) -> TargetFix | None:
        """C's visual fix, when the selected C has one (`nav.fix.enabled`; an oracle R's angles drawn from `seed`)."""
        return self._handing("cr", ("fix",), lambda: self.components.fix(self.inputs, seed))

    @property
    def fix_threshold(self) -> float:
        """The L value above which the visual fix places the next vertex: the learned L's `nav.fix.gate_l`, or
        the oracle L's value at `nav.fix.gate_m` on its fitted curve."""
        nav = self.params.nav
        return nav.fix.gate_l if self.components.l_kind == "learned" else self.curves[0].at(nav.fix.gate_m)

    def oracle_reach(self, narrow: bool = False, seed: int = 0) -> OracleReachability:
        """L_oracle for PTM (C with the hint, panoramas), or for SPTM (C without it, narrow view)."""
        return OracleComponents(self.params).reach(self.inputs, narrow, seed)

    def oracle_rotation(self, seed: int = 0) -> OracleRotation:
        """R_oracle: exact while the views overlap."""
        return OracleComponents(self.params).rotation(self.inputs, seed)

    def oracle_controller(self, narrow: bool = False) -> LocalOracleController:
        """C_oracle: a local controller (for SPTM's narrow view it must face its target to see it)."""
        return OracleComponents(self.params).controller(self.inputs, narrow)

    def measures(self, topo: TopoMap, steps: list[Step]) -> dict[str, Any]:
        """Size, coverage and edge error of a map built from `steps` (ptm.experiments.measures)."""
        return map_measures(
            topo,
            self.truth.lattice.positions,
            steps,
            self.rooms,
            self.params.explore.explored_radius_m,
            self.params.nav.localization.radius_m,
        )

    def world(self, seed: int) -> NavWorld:
        """A navigation world with its own motion noise stream."""
        return NavWorld(self.scene, MotionModel(self.params.motion, np.random.default_rng(seed)), self.observer)

    def episode_world(self, sequence: int, episode: int) -> NavWorld:
        """The world of one navigation episode, its motion noise drawn from the house, sequence and episode alone:
        no other episode's steps move it, and every method meets the same noise in the same episode."""
        seed = np.random.SeedSequence(
            self.params.seed, spawn_key=(43, zlib.crc32(self.name.encode()), sequence, episode)
        )
        return NavWorld(self.scene, MotionModel(self.params.motion, np.random.default_rng(seed)), self.observer)

    def episode_seed(self, sequence: int, episode: int) -> int:
        """The seed of one navigation episode's oracles, from the house, sequence and episode alone (as its motion
        noise): an oracle's draws then do not hang on the episodes before it, and episodes can step side by side."""
        seed = np.random.SeedSequence(
            self.params.seed, spawn_key=(47, zlib.crc32(self.name.encode()), sequence, episode)
        )
        return int(seed.generate_state(1)[0])

    def close(self) -> None:
        """Release the pybullet client."""
        self.scene.close()
