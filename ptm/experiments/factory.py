"""The one component switch: `components: oracle | learned` builds C, L and R for PTM and for SPTM.

Every experiment, `ptm show map`, the benches and the navigators take their components from here, and
every result row records `label`. Oracles read the true pose (ptm.models.oracles); learned components
read the observations' embeddings and need the trained networks (`ptm train ...`). For an ablation,
learned components can hand some of their roles (C, L, R) to the oracles (`with_oracles`): each such
oracle reads the true pose, and PTM's oracle L follows the measured success of the C that drives: the
local oracle C's, or beside the learned C that C's own (`oracle_l_curves`, `oracle.l_follows`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from ptm.config import Params
from ptm.data.ground_truth import GroundTruth
from ptm.data.obs_store import ObservationStore
from ptm.data.observations import BlindObserver, Observer
from ptm.errors import InputError
from ptm.models.components import Controller, Reachability, Rotation, TargetFix
from ptm.models.l_curve import read_curve
from ptm.models.oracles import LCurve, LocalOracleController, OracleReachability, OracleRotation
from ptm.models.platt import ScoreCalibration
from ptm.models.trained import HEADS, OWN_CACHE_NETWORKS, TrainedHead, load_head

ROLES = ("c", "l", "r")  # the networks a learned run may hand to the oracles (SPTM's L and C included)


def components_label(params: Params, oracles: frozenset[str] | list[str] = frozenset()) -> str:
    """What result rows record as their components, from params alone (no network is loaded); `oracles`:
    the roles a learned run hands to the oracles."""
    learned = [role.upper() for role in ROLES if role not in oracles]
    if params.components == "oracle" or not learned:
        return "oracle C, L, R"
    encoder = f"{params.training.encoder} encoder"
    if params.networks.sptm.encoder == "own" and params.training.encoder != "end_to_end":
        encoder += "; SPTM's own encoders"
    label = f"learned {', '.join(learned)} ({encoder})"
    swapped = [role.upper() for role in ROLES if role in oracles]
    return f"{label}; oracle {', '.join(swapped)}" if swapped else label


@dataclass(frozen=True)
class HouseInputs:
    """What the components need of one house; they are built from it and never call back into an experiment."""

    name: str
    truth: GroundTruth
    curves: tuple[LCurve, LCurve]  # oracle L for C with the hint (PTM) and without it (SPTM)
    store: ObservationStore | None = None  # the panoramas, when pixels were asked for


@dataclass
class OracleComponents:
    """Ground-truth components, each as limited as the network it stands for."""

    params: Params
    kind: str = "oracle"

    @property
    def label(self) -> str:
        """What result rows record."""
        return components_label(self.params)

    @property
    def l_kind(self) -> str:
        """Whose thresholds PTM's L takes (`thresholds.oracle`)."""
        return "oracle"

    @property
    def oracles(self) -> frozenset[str]:
        """The roles the oracles play: every one."""
        return frozenset(ROLES)

    def with_oracles(self, roles: frozenset[str]) -> OracleComponents:
        """Every role is an oracle already."""
        return self

    def oracle_l_curves(self, curves: tuple[LCurve, LCurve], of_learned_c: bool = False) -> tuple[LCurve, LCurve]:
        """The curves the oracle L takes: the local oracle C's (an oracle run has no learned C)."""
        return curves

    def observer(self, house: HouseInputs) -> Observer:
        """Oracles need no pixels."""
        return BlindObserver()

    def reach(self, house: HouseInputs, sptm: bool = False, seed: int = 0) -> OracleReachability:
        """Oracle L for PTM (C with the hint, panoramas) or SPTM (C without it, narrow view)."""
        params = self.params
        return OracleReachability(
            house.truth,
            house.curves[1 if sptm else 0],
            params.camera.sptm_fov_deg if sptm else None,
            params.oracle.l_noise_std,
            np.random.default_rng(seed),
        )

    def rotation(self, house: HouseInputs, seed: int = 0) -> OracleRotation:
        """Oracle R: exact while the views overlap."""
        oracle = self.params.oracle
        return OracleRotation(house.truth, oracle.r_overlap_m, oracle.r_noise_deg, np.random.default_rng(seed))

    def controller(self, house: HouseInputs, sptm: bool = False, hint: bool = True) -> LocalOracleController:
        """The local oracle C (for SPTM's narrow view it must face its target to see it); without a hint it acts
        on what it sees."""
        return LocalOracleController.of(house.truth, self.params, self.params.camera.sptm_fov_deg if sptm else None)

    def fix(self, house: HouseInputs, seed: int = 0) -> TargetFix | None:
        """None: the local oracle C places a target it sees by itself."""
        return None


NETWORKS = tuple(HEADS)  # what navigation loads


@lru_cache(maxsize=4)
def _networks(data_dir: str, mtime_key: str) -> dict[str, TrainedHead]:
    from ptm.learn.store import weights_path

    return {name: load_head(weights_path(Path(data_dir), name), name) for name in NETWORKS}


def _weights_key(data_dir: Path) -> str:
    from ptm.learn.store import weights_path

    return ",".join(
        str(weights_path(data_dir, name).stat().st_mtime_ns) if weights_path(data_dir, name).is_file() else "-"
        for name in NETWORKS
    )


@dataclass
class LearnedComponents:
    """The trained networks on the frozen encoder's embeddings."""

    params: Params
    data_dir: Path
    kind: str = "learned"
    nets: dict[str, TrainedHead] = field(default_factory=dict)
    oracles: frozenset[str] = frozenset()  # roles handed to the oracles (an ablation)
    calibration: ScoreCalibration = field(default_factory=ScoreCalibration)  # L's, read with the networks

    def __post_init__(self) -> None:
        unknown = set(self.oracles) - set(ROLES)
        if unknown:
            raise InputError(f"oracles: unknown role {sorted(unknown)[0]!r} (expected some of {list(ROLES)})")
        self.nets = _networks(str(Path(self.data_dir).resolve()), _weights_key(Path(self.data_dir)))
        from ptm.learn.store import l_calibration

        self.calibration = l_calibration(self.params, Path(self.data_dir))
        self._oracle = OracleComponents(self.params)

    @property
    def label(self) -> str:
        """What result rows record."""
        return components_label(self.params, self.oracles)

    @property
    def l_kind(self) -> str:
        """Whose thresholds PTM's L takes: `thresholds.learned`, or the oracle's radii when L is handed over."""
        return "oracle" if "l" in self.oracles else "learned"

    def with_oracles(self, roles: frozenset[str]) -> LearnedComponents:
        """The same networks with `roles` handed to the oracles."""
        return self if frozenset(roles) == self.oracles else replace(self, oracles=frozenset(roles))

    def oracle_l_curves(self, curves: tuple[LCurve, LCurve], of_learned_c: bool = False) -> tuple[LCurve, LCurve]:
        """The curves the oracle L takes: PTM's fitted to the learned C's own rollouts while that C drives
        (`oracle.l_follows: driving_c`) or when asked (`of_learned_c`, with C handed over too), else `curves`
        (the local oracle C's); SPTM's stay `curves`'."""
        follows_learned = of_learned_c or ("c" not in self.oracles and self.params.oracle.l_follows == "driving_c")
        if "l" not in self.oracles or not follows_learned:
            return curves
        from ptm.learn.store import controller_curve_path

        path = controller_curve_path(self.data_dir)
        return read_curve(path, missing="the oracle L's curve for the trained C (run `ptm train l`)"), curves[1]

    def observer(self, house: HouseInputs) -> Observer:
        """Observations carry the house's cached embeddings, the rows of the own caches of the networks trained
        with encoders of their own that cached this house (`ptm.learn.own_cache`), and panoramas when the
        house's store is open."""
        from ptm.learn.embeddings import EmbeddingObserver
        from ptm.learn.store import embedding_tables, own_embedding_path, own_embedding_table

        table = embedding_tables(self.params, self.data_dir, [house.name])[house.name]
        own = {
            name: own_embedding_table(self.data_dir, name, house.name)
            for name in OWN_CACHE_NETWORKS
            if self.nets[name].hparams.get("end_to_end")
            and own_embedding_path(self.data_dir, name, house.name).is_file()
        }
        return EmbeddingObserver(table, house.store, own)

    def reach(self, house: HouseInputs, sptm: bool = False, seed: int = 0) -> Reachability:
        """L (PTM) or SPTM's retrieval network."""
        from ptm.models.learned import LearnedReachability

        if "l" in self.oracles:
            return self._oracle.reach(house, sptm, seed)
        if sptm:
            return LearnedReachability(self.nets["sptm_retrieval"])
        return LearnedReachability(self.nets["l"], self.calibration)

    def rotation(self, house: HouseInputs, seed: int = 0) -> Rotation:
        """R."""
        from ptm.models.learned import LearnedRotation

        if "r" in self.oracles:
            return self._oracle.rotation(house, seed)
        return LearnedRotation(self.nets["r"])

    def controller(self, house: HouseInputs, sptm: bool = False, hint: bool = True) -> Controller:
        """C (PTM), C trained without delta p (`hint=False`) or SPTM's locomotion network."""
        from ptm.models.learned import LearnedController

        if "c" in self.oracles:
            return self._oracle.controller(house, sptm, hint)
        return LearnedController(
            self.nets["sptm_locomotion" if sptm else ("c" if hint else "c_nohint")],
            self.params.training.c.samples_actions,
            self.params.seed,
        )

    def fix(self, house: HouseInputs, seed: int = 0) -> TargetFix | None:
        """C's visual fix (`nav.fix.enabled`): the trained locator with the selected R, its bearing the flow
        bearing's with `nav.fix.bearing: flow`; None when C is the local oracle C (it places a target it sees by
        itself) or the fix is off. An oracle R draws from `seed` + 1, apart from the navigator's own R's `seed`."""
        from ptm.models.learned import LearnedTargetFix

        if "c" in self.oracles or not self.params.nav.fix.enabled:
            return None
        return LearnedTargetFix(self.nets["locator"], self.rotation(house, seed + 1), self.params.fix_window_bins)


def make_components(params: Params, data_dir: Path) -> OracleComponents | LearnedComponents:
    """The components params select."""
    if params.components == "oracle":
        return OracleComponents(params)
    return LearnedComponents(params, Path(data_dir))
