"""The navigation methods an experiment's `builder` names: how each builds its maps, grows one step by step,
localizes and navigates. Each is a `NavigationMethod`; `ptm.experiments.evaluators.NAVIGATION_METHODS` names
where each lives, so adding a method is that object and its one entry there."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from ptm.config import Thresholds
from ptm.data.observations import Step
from ptm.experiments.common import Evaluation, method_thresholds, ptm_builder, ptm_snapshots, sptm_map
from ptm.experiments.context import HouseContext
from ptm.experiments.evaluators import load_method
from ptm.experiments.spec import MethodSpec
from ptm.memory.graph import TopoMap
from ptm.memory.ptm_builder import raised_shortcut_threshold
from ptm.models.components import Reachability
from ptm.models.oracles import LCurve
from ptm.nav.episodes import Navigator

MapKey = tuple[str, int]  # (method id, exploration length)
MAP_ROLES = frozenset({"l", "r"})  # what a map is built with (and its default thresholds); C only drives on it


class MapGrowth(Protocol):
    """A map fed one exploration step at a time (Figure 5's curves)."""

    def add(self, step: Step) -> None:
        """Take the next step."""

    @property
    def topo(self) -> TopoMap:
        """The map as it stands."""


@dataclass(frozen=True)
class NavigationMethod:
    """What one builder name does, on one house's components."""

    maps: Callable[[HouseContext, list[Step], list[MethodSpec], list[int], bool], dict[MapKey, TopoMap]]
    navigator: Callable[[Evaluation, HouseContext, TopoMap, MethodSpec, int], Navigator]  # int: the oracles' seed
    growth: Callable[[HouseContext, list[Step], MethodSpec], MapGrowth]
    localizer: Callable[[HouseContext], Reachability]  # the L that places a query on its map
    thresholds: Callable[[Thresholds, MethodSpec], tuple[float | None, float | None]] = lambda defaults, method: (
        None,
        None,
    )  # (theta_shortcut, theta_sparsify) its table rows record


def method_maps(
    context: HouseContext, steps: list[Step], methods: list[MethodSpec], lengths: list[int], turned: bool = True
) -> dict[MapKey, TopoMap]:
    """{(method id, length): map} for the map-building methods, each built with its own L and R (methods
    that hand L or R to the oracles build on `method_context`); methods that differ only in C share their
    maps, which C does not touch, unless their oracle L follows that C (its curves then differ). Without
    `turned`, unsparsified PTMs are graphs alone: R is never asked, their shortcuts' rotations are NaN."""
    groups: dict[tuple[frozenset[str], tuple[LCurve, LCurve]], tuple[HouseContext, list[MethodSpec]]] = {}
    for method in methods:
        handed = method_context(context, method)
        groups.setdefault((frozenset(method.oracles) & MAP_ROLES, handed.curves), (handed, []))[1].append(method)
    maps = {}
    for handed, group in groups.values():
        maps.update(component_maps(handed, steps, group, lengths, turned))
    return maps


def method_context(context: HouseContext, method: MethodSpec) -> HouseContext:
    """The house with the method's networks handed to their oracles (`oracles`, `l_of_learned_c`)."""
    return context.with_oracles(frozenset(method.oracles), method.l_of_learned_c)


def component_maps(
    context: HouseContext, steps: list[Step], methods: list[MethodSpec], lengths: list[int], turned: bool = True
) -> dict[MapKey, TopoMap]:
    """`method_maps` of methods on one context's components: each builder's methods built together by its
    `NavigationMethod.maps`, returned in the methods' order."""
    built: dict[MapKey, TopoMap] = {}
    for builder in dict.fromkeys(method.builder for method in methods):
        built.update(
            load_method(builder).maps(
                context, steps, [method for method in methods if method.builder == builder], lengths, turned
            )
        )
    return {(method.id, length): built[(method.id, length)] for method in methods for length in lengths}


def ptm_maps(
    context: HouseContext, steps: list[Step], methods: list[MethodSpec], lengths: list[int], turned: bool = True
) -> dict[MapKey, TopoMap]:
    """PTM maps: methods with equal thresholds share a build, and unsparsified PTMs share the build at their
    lowest theta_shortcut (the others are that map less its weaker shortcuts: `raised_shortcut_threshold`);
    without `turned` those are built without R."""
    builds: dict[tuple[float, float | None], dict[int, TopoMap]] = {}
    lowest = (
        min(
            (method_thresholds(context.thresholds, method)[0] for method in methods if method.unsparsified), default=0.0
        ),
        None,
    )
    maps = {}
    for method in methods:
        thresholds = method_thresholds(context.thresholds, method)
        if thresholds not in builds:
            if method.unsparsified and thresholds != lowest:
                if lowest not in builds:
                    builds[lowest] = ptm_snapshots(context, steps, *lowest, lengths, turned)
                builds[thresholds] = {
                    length: raised_shortcut_threshold(topo, thresholds[0]) for length, topo in builds[lowest].items()
                }
            else:
                builds[thresholds] = ptm_snapshots(
                    context, steps, *thresholds, lengths, turned or not method.unsparsified
                )
        maps.update({(method.id, length): builds[thresholds][length] for length in lengths})
    return maps


def sptm_maps(
    context: HouseContext, steps: list[Step], methods: list[MethodSpec], lengths: list[int], turned: bool = True
) -> dict[MapKey, TopoMap]:
    """SPTM's graphs, one build per method and length on the sequence's prefix (its edges carry no rotation:
    `turned` changes nothing)."""
    return {
        (method.id, length): sptm_map(context, steps[:length], method.keep_fraction)
        for method in methods
        for length in lengths
    }


def frames_map(steps: list[Step], stride: int) -> TopoMap:
    """A map of every `stride`-th frame's observation, without edges (for size and coverage only)."""
    topo = TopoMap("sptm")
    for index in range(0, len(steps), stride):
        topo.add_vertex(index, steps[index].observation)
    return topo


@dataclass
class FramesGrowth:
    """SPTM's memory as it grows: every `stride`-th frame so far (its size and coverage need no shortcuts)."""

    stride: int
    steps: list[Step] = field(default_factory=list)

    def add(self, step: Step) -> None:
        """Take the next step."""
        self.steps.append(step)

    @property
    def topo(self) -> TopoMap:
        """The kept frames as a map without edges."""
        return frames_map(self.steps, self.stride)


def sptm_growth(context: HouseContext, steps: list[Step], method: MethodSpec) -> FramesGrowth:
    """Every `sptm_subsampling`-th frame, and one in round(1 / keep_fraction) of those when sparsified."""
    return FramesGrowth(context.params.memory.sptm.subsampling * max(1, round(1.0 / method.keep_fraction)))


PTM = NavigationMethod(
    maps=ptm_maps,
    navigator=lambda evaluation, context, topo, method, seed: evaluation.ptm_navigator(
        context, topo, method.reach, method.fix, seed
    ),
    growth=lambda context, steps, method: ptm_builder(context, *method_thresholds(context.thresholds, method), steps),
    localizer=lambda context: context.reach(),
    thresholds=method_thresholds,
)
SPTM = NavigationMethod(
    maps=sptm_maps,
    navigator=lambda evaluation, context, topo, method, seed: evaluation.sptm_navigator(
        context, topo, method.reach, method.local, seed
    ),
    growth=sptm_growth,
    localizer=lambda context: context.reach(sptm=True),
)
