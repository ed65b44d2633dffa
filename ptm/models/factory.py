"""The one component switch: `components: oracle | learned` builds C, L and R for PTM and for SPTM.

Every experiment, `ptm show map`, the benches and the navigators take their components from here, and
every result row records `label`. Oracles read the true pose (ptm.models.oracles); learned components
read the observations' embeddings and need the trained networks (`ptm train ...`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from ptm.config import Params
from ptm.data.observations import BlindObserver, Observer
from ptm.models.components import Controller, Reachability, Rotation


def components_label(params: Params) -> str:
    """What result rows record as their components, from params alone (no network is loaded)."""
    if params.components == "oracle":
        return "oracle C, L, R"
    return f"learned C, L, R ({params.training.encoder} encoder)"


@dataclass
class OracleComponents:
    """Ground-truth components, each as limited as the network it stands for."""

    params: Params
    kind: str = "oracle"

    @property
    def label(self) -> str:
        """What result rows record."""
        return components_label(self.params)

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
    nets = {name: load_weights(weights_path(root, name), name, PairModule)
            for name in ("c", "c_nohint", "l", "sptm_retrieval", "sptm_locomotion")}
    nets["r"] = load_weights(weights_path(root, "r"), "r", RotationModule)
    for name, net in nets.items():
        if net.encoder is not None:
            raise ValueError(f"{weights_path(root, name)}: trained end to end (its own encoder); navigating with it "
                             "needs its encoder run on pixels, which the learned components do not do yet: evaluate "
                             "with training.encoder: frozen")
    return nets


def _weights_key(data_dir: Path) -> str:
    from ptm.learn.store import weights_path

    return ",".join(str(weights_path(data_dir, name).stat().st_mtime_ns) if weights_path(data_dir, name).is_file()
                    else "-" for name in ("c", "c_nohint", "l", "r", "sptm_retrieval", "sptm_locomotion"))


@dataclass
class LearnedComponents:
    """The trained networks on the frozen encoder's embeddings."""

    params: Params
    data_dir: Path
    kind: str = "learned"
    nets: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.nets = _networks(str(Path(self.data_dir).resolve()), _weights_key(Path(self.data_dir)))

    @property
    def label(self) -> str:
        """What result rows record."""
        return components_label(self.params)

    def observer(self, context: Any) -> Observer:
        """Observations carry the house's cached embeddings (and panoramas when the context has the store open)."""
        from ptm.learn.embeddings import EmbeddingObserver
        from ptm.learn.store import embedding_tables

        table = embedding_tables(self.params, self.data_dir, [context.name])[context.name]
        return EmbeddingObserver(table, context.store)

    def reach(self, context: Any, sptm: bool = False, seed: int = 0) -> Reachability:
        """L (PTM) or SPTM's retrieval network."""
        from ptm.models.learned import LearnedReachability

        return LearnedReachability(self.nets["sptm_retrieval" if sptm else "l"])

    def rotation(self, context: Any, seed: int = 0) -> Rotation:
        """R."""
        from ptm.models.learned import LearnedRotation

        return LearnedRotation(self.nets["r"])

    def controller(self, context: Any, sptm: bool = False, hint: bool = True) -> Controller:
        """C (PTM), C trained without delta p (`hint=False`) or SPTM's locomotion network."""
        from ptm.models.learned import LearnedController

        return LearnedController(self.nets["sptm_locomotion" if sptm else ("c" if hint else "c_nohint")],
                                 self.params.training.samples_actions, self.params.seed)


def make_components(params: Params, data_dir: Path) -> OracleComponents | LearnedComponents:
    """The components params select."""
    if params.components == "oracle":
        return OracleComponents(params)
    return LearnedComponents(params, Path(data_dir))

