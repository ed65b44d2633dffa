"""The one component switch: `components: oracle | learned` builds C, L and R for PTM and for SPTM.

Every experiment, `ptm show map`, the benches and the navigators take their components from here, and
every result row records `label`. Oracles read the true pose (ptm.models.oracles); learned components
read the observations' embeddings and need the trained networks (`ptm train ...`). For an ablation,
learned components can hand some of their roles (C, L, R) to the oracles (`with_oracles`): each such
oracle reads the true pose, and PTM's oracle L is the one fitted to the local oracle C, not to the
learned C beside it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

from ptm.config import Params
from ptm.data.observations import BlindObserver, Observer
from ptm.errors import InputError
from ptm.models.components import Controller, Reachability, Rotation

ROLES = ("c", "l", "r")  # the networks a learned run may hand to the oracles (SPTM's L and C included)


def components_label(params: Params, oracles: frozenset[str] | list[str] = frozenset()) -> str:
    """What result rows record as their components, from params alone (no network is loaded); `oracles`:
    the roles a learned run hands to the oracles."""
    learned = [role.upper() for role in ROLES if role not in oracles]
    if params.components == "oracle" or not learned:
        return "oracle C, L, R"
    label = f"learned {', '.join(learned)} ({params.training.encoder} encoder)"
    swapped = [role.upper() for role in ROLES if role in oracles]
    return f"{label}; oracle {', '.join(swapped)}" if swapped else label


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

    def with_oracles(self, roles: frozenset[str]) -> OracleComponents:
        """Every role is an oracle already."""
        return self

    def observer(self, context: Any) -> Observer:
        """Oracles need no pixels."""
        return BlindObserver()

    def reach(self, context: Any, sptm: bool = False, seed: int = 0) -> Reachability:
        """Oracle L for PTM (C with the hint) or SPTM (C without it, narrow view)."""
        return context.oracle_reach(narrow=sptm, seed=seed)

    def rotation(self, context: Any, seed: int = 0) -> Rotation:
        """Oracle R."""
        return context.oracle_rotation(seed=seed)

    def controller(self, context: Any, sptm: bool = False, hint: bool = True) -> Controller:
        """The local oracle C (narrow view for SPTM); without a hint it acts on what it sees."""
        return context.oracle_controller(narrow=sptm)


@lru_cache(maxsize=4)
def _networks(data_dir: str, mtime_key: str) -> dict[str, Any]:
    from ptm.learn.modules import PairModule, RotationModule
    from ptm.learn.store import load_weights, weights_path

    root = Path(data_dir)
    nets: dict[str, PairModule | RotationModule] = {
        name: load_weights(weights_path(root, name), name, PairModule)
        for name in ("c", "c_nohint", "l", "sptm_retrieval", "sptm_locomotion")
    }
    nets["r"] = load_weights(weights_path(root, "r"), "r", RotationModule)
    for name, net in nets.items():
        if net.encoder is not None:
            raise InputError(
                f"{weights_path(root, name)}: trained end to end (its own encoder); navigating with it "
                "needs its encoder run on pixels, which the learned components do not do yet: evaluate "
                "with training.encoder: frozen"
            )
    return nets


def _weights_key(data_dir: Path) -> str:
    from ptm.learn.store import weights_path

    return ",".join(
        str(weights_path(data_dir, name).stat().st_mtime_ns) if weights_path(data_dir, name).is_file() else "-"
        for name in ("c", "c_nohint", "l", "r", "sptm_retrieval", "sptm_locomotion")
    )


@dataclass
class LearnedComponents:
    """The trained networks on the frozen encoder's embeddings."""

    params: Params
    data_dir: Path
    kind: str = "learned"
    nets: dict[str, Any] = field(default_factory=dict)
    oracles: frozenset[str] = frozenset()  # roles handed to the oracles (an ablation)

    def __post_init__(self) -> None:
        unknown = set(self.oracles) - set(ROLES)
        if unknown:
            raise InputError(f"oracles: unknown role {sorted(unknown)[0]!r} (expected some of {list(ROLES)})")
        self.nets = _networks(str(Path(self.data_dir).resolve()), _weights_key(Path(self.data_dir)))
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

    def observer(self, context: Any) -> Observer:
        """Observations carry the house's cached embeddings (and panoramas when the context has the store open)."""
        from ptm.learn.embeddings import EmbeddingObserver
        from ptm.learn.store import embedding_tables

        table = embedding_tables(self.params, self.data_dir, [context.name])[context.name]
        return EmbeddingObserver(table, context.store)

    def reach(self, context: Any, sptm: bool = False, seed: int = 0) -> Reachability:
        """L (PTM) or SPTM's retrieval network."""
        from ptm.models.learned import LearnedReachability

        if "l" in self.oracles:
            return self._oracle.reach(context, sptm, seed)
        return LearnedReachability(self.nets["sptm_retrieval" if sptm else "l"])

    def rotation(self, context: Any, seed: int = 0) -> Rotation:
        """R."""
        from ptm.models.learned import LearnedRotation

        if "r" in self.oracles:
            return self._oracle.rotation(context, seed)
        return LearnedRotation(self.nets["r"])

    def controller(self, context: Any, sptm: bool = False, hint: bool = True) -> Controller:
        """C (PTM), C trained without delta p (`hint=False`) or SPTM's locomotion network."""
        from ptm.models.learned import LearnedController

        if "c" in self.oracles:
            return self._oracle.controller(context, sptm, hint)
        return LearnedController(
            self.nets["sptm_locomotion" if sptm else ("c" if hint else "c_nohint")],
            self.params.training.samples_actions,
            self.params.seed,
        )


def make_components(params: Params, data_dir: Path) -> OracleComponents | LearnedComponents:
    """The components params select."""
    if params.components == "oracle":
        return OracleComponents(params)
    return LearnedComponents(params, Path(data_dir))
