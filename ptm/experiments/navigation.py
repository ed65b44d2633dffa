"""Navigation experiments (Tables 1 and 3): every method's map at every exploration length, the same episodes.

`summary: success` gives success (%), SPL and the rest per method and length (Table 1);
`summary: relative_path` gives, on the episodes where every method succeeded, the mean over episodes
of 100 x path / the reference method's path (Table 3; our reading of "length of executed path compared
to the baseline": a per-episode ratio, so long episodes do not dominate), how many episodes that is, and
each method's paths over its own successes against the shortest path, with its SPL, for where few
episodes succeed for every method.

A method of a learned run may hand some of its networks to their oracles (`oracles: [c, l, r]`, the
ablation experiment): it then builds its map and navigates with those oracles and the rest learned, on
the same episodes, and its rows name the mix in `components`. With `swapped_panoramas` it navigates its
own map with each vertex's panorama swapped for a random place's: what the map's pictures are worth.
"""

from __future__ import annotations

import dataclasses
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any, cast

import numpy as np
import pandas as pd

from ptm.data.observations import Step
from ptm.experiments.common import Evaluation
from ptm.experiments.context import HouseContext
from ptm.experiments.episode_cache import group_key, keep_group, read_group
from ptm.experiments.evaluators import load_method
from ptm.experiments.methods import MapKey, method_context, method_maps
from ptm.experiments.result import Outcome, units_frame
from ptm.experiments.spec import MethodSpec, NavigationSpec
from ptm.memory.graph import TopoMap
from ptm.models.lockstep import in_lockstep
from ptm.nav.episodes import EpisodeSpec, Navigator, run_episode


def episode_rows(evaluation: Evaluation, spec: NavigationSpec, lengths: list[int]) -> pd.DataFrame:
    """Every episode of every method, house, sequence and exploration length (with the map's measures)."""
    params, nav = evaluation.params, evaluation.params.nav
    evaluation.expect(
        spec.name,
        params.explore.sequences_per_house * len(spec.methods) * len(lengths) * nav.episodes_per_house,
        "episode",
    )
    return pd.DataFrame(evaluation.per_house(house_episodes, spec, lengths, by_sequence=True).rows)


def house_episodes(
    evaluation: Evaluation, context: HouseContext, spec: NavigationSpec, lengths: list[int]
) -> list[dict]:
    """`episode_rows` of one house; groups an earlier experiment ran are read from `ptm.experiments.episode_cache`
    (their maps are not built), the others run (`_run_groups`) and are kept."""
    rows = []
    episodes = evaluation.episodes(context)
    for sequence, steps in evaluation.sequences(context):
        keys = {
            (method.id, length): group_key(
                evaluation.params, evaluation.data_dir, context.name, sequence, method, length
            )
            for method in spec.methods
            for length in lengths
        }
        groups = {
            mapped: group
            for mapped, key in keys.items()
            if key is not None and (group := read_group(evaluation.data_dir, key)) is not None
        }
        evaluation.advance(sum(len(group["rows"]) for group in groups.values()))
        pending = [
            (method, length) for method in spec.methods for length in lengths if (method.id, length) not in groups
        ]
        building = list({method.id: method for method, _ in pending}.values())
        maps = method_maps(context, steps, building, lengths) if building else {}
        ran = _run_groups(evaluation, GroupSource(context, sequence, steps, maps, episodes), pending)
        for mapped, group in ran.items():
            if keys[mapped] is not None:
                keep_group(evaluation.data_dir, cast(str, keys[mapped]), group["rows"], group["measures"])
        groups.update(ran)
        for method in spec.methods:
            thresholds = load_method(method.builder).thresholds(method_context(context, method).thresholds, method)
            for length in lengths:
                group = groups[(method.id, length)]
                measures = group["measures"]
                rows += [
                    {
                        "method": method.id,
                        "length": length,
                        "house": context.name,
                        "sequence": sequence,
                        "theta_shortcut": thresholds[0],
                        "theta_sparsify": thresholds[1],
                        "vertices": measures["vertices"],
                        "coverage_pct": measures["coverage_pct"],
                        **row,
                    }
                    for row in group["rows"]
                ]
    return rows


@dataclass(frozen=True)
class GroupSource:
    """What a sequence's groups of episodes run on: the house, the sequence's steps, its maps, the episodes."""

    context: HouseContext
    sequence: int
    steps: list[Step]
    maps: dict[MapKey, TopoMap]
    episodes: list[EpisodeSpec]


def _run_groups(
    evaluation: Evaluation, source: GroupSource, pending: list[tuple[MethodSpec, int]]
) -> dict[MapKey, dict[str, Any]]:
    """Each pending (method, length) group's rows and its map's measures. Each episode gets a navigator of its own,
    its oracles seeded by the episode (`HouseContext.episode_seed`), and a group's navigators share its learned
    L, R and fix (`HouseContext.for_group`). With `parallel.lockstep` and learned components, the episodes run
    side by side, the networks' products batched (`ptm.models.lockstep`); else one after another."""
    runs: dict[MapKey, list[Callable[[], dict[str, Any]]]] = {}
    for method, length in pending:
        make = _navigator_maker(evaluation, source, method, length)  # one per group: its navigators share L, R, fix
        runs[(method.id, length)] = [
            partial(_episode_row, evaluation, source, make, episode) for episode in source.episodes
        ]
    if evaluation.params.parallel.lockstep and source.context.components.kind == "learned":
        stepped = dict(zip(runs, _batched_rows(list(runs.values()))))
    else:
        stepped = {mapped: [run() for run in group] for mapped, group in runs.items()}
    groups = {}
    for mapped, rows in stepped.items():
        measures = source.context.measures(source.maps[mapped], source.steps[: mapped[1]])
        groups[mapped] = {
            "rows": rows,
            "measures": {"vertices": measures["vertices"], "coverage_pct": measures["coverage_pct"]},
        }
    return groups


def _batched_rows(groups: list[list[Callable[[], dict[str, Any]]]]) -> list[list[dict]]:
    """Each group's rows, every episode of every group in one lockstep run, each group a cohort of its own: its
    products batch its own episodes alone, so its rows do not depend on which other groups run beside it (the
    kept groups of `ptm.experiments.episode_cache` then read as they would run)."""
    tasks = [run for runs in groups for run in runs]
    rows = in_lockstep(tasks, [number for number, runs in enumerate(groups) for _ in runs])
    bounds = np.cumsum([0, *(len(runs) for runs in groups)])
    return [rows[bounds[at] : bounds[at + 1]] for at in range(len(groups))]


def _navigator_maker(
    evaluation: Evaluation, source: GroupSource, method: MethodSpec, length: int
) -> Callable[[EpisodeSpec], Navigator]:
    """A function building the method's navigator for an episode on its map of the first `length` steps (the
    map's panoramas swapped for random places' with `swapped_panoramas`): the navigators it builds share one
    learned L, R and fix, and with them what those answered (`HouseContext.for_group`); oracles draw from the
    episode's seed."""
    context = method_context(source.context, method).for_group()
    topo = source.maps[(method.id, length)]
    shown = swapped_panoramas(topo, source.context, source.sequence, length) if method.swapped_panoramas else topo
    navigation = load_method(method.builder)
    return lambda episode: navigation.navigator(
        evaluation, context, shown, method, context.episode_seed(source.sequence, episode.number)
    )


def _episode_row(
    evaluation: Evaluation,
    source: GroupSource,
    navigator: Callable[[EpisodeSpec], Navigator],
    episode: EpisodeSpec,
) -> dict[str, Any]:
    """One episode's row, in its own world (`HouseContext.episode_world`)."""
    nav, context = evaluation.params.nav, source.context
    world = context.episode_world(source.sequence, episode.number)
    row = run_episode(navigator(episode), world, context.truth, episode, nav.step_budget, nav.success_radius_m)
    evaluation.advance()
    return row


def swapped_panoramas(topo: TopoMap, context: HouseContext, sequence: int, length: int) -> TopoMap:
    """`topo` with each vertex's observation replaced by a random place's, drawn from the house, sequence and
    length alone (no other row's draws move it), its graph shared."""
    seed = np.random.SeedSequence(
        context.params.seed, spawn_key=(37, zlib.crc32(context.name.encode()), sequence, length)
    )
    rng = np.random.default_rng(seed)
    shown = {vertex: context.random_observation(rng) for vertex in sorted(topo.observations)}
    return dataclasses.replace(topo, observations=shown)


def success_table(rows: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Mean success (%), SPL and the rest per method and length; units: one per episode."""
    table = (
        rows.groupby(["method", "length"], sort=False)
        .agg(
            success_pct=("success", lambda s: 100.0 * s.mean()),
            spl=("spl", "mean"),
            soft_spl=("soft_spl", "mean"),
            path_length_m=("path_length_m", "mean"),
            steps=("steps", "mean"),
            replans=("replans", "mean"),
            vertices=("vertices", "mean"),
            coverage_pct=("coverage_pct", "mean"),
            theta_shortcut=("theta_shortcut", "first"),
            theta_sparsify=("theta_sparsify", "first"),
            episodes=("success", "size"),
        )
        .reset_index()
    )
    units = units_frame(
        [
            {
                "method": row.method,
                "setting": row.length,
                "house": row.house,
                "unit": f"{row.sequence}/{row.episode}",
                "value": 100.0 * float(row.success),
            }
            for row in rows.itertuples()
        ]
    )
    return table, units


def own_success_paths(rows: pd.DataFrame) -> pd.DataFrame:
    """Per method and length, each method on its own episodes: success (%), its successes, the mean over them
    of 100 x path / shortest path, and SPL over every episode (failures 0): Table 3's paths read where few
    episodes succeed for every method."""
    successes = rows[rows["success"].astype(bool)]
    stretch = (100.0 * successes["path_length_m"] / successes["shortest_m"]).groupby(
        [successes["method"], successes["length"]], sort=False
    )
    table = (
        success_table(rows)[0]
        .set_index(["method", "length"])[["success_pct", "spl", "episodes"]]
        .join(stretch.agg(["size", "mean"]).rename(columns={"size": "own_successes", "mean": "path_over_shortest_pct"}))
    )
    return table.fillna({"own_successes": 0}).astype({"own_successes": int})


def relative_path_table(rows: pd.DataFrame, reference: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """On episodes every method succeeded in: mean per-episode path relative to `reference` (%); beside it each
    method's own successes (`own_success_paths`)."""
    key = ["length", "house", "sequence", "episode"]
    paths = rows.pivot_table(index=key, columns="method", values="path_length_m", aggfunc="first")
    succeeded = rows.pivot_table(index=key, columns="method", values="success", aggfunc="first").astype(bool)
    kept = paths[succeeded.all(axis=1)]
    relative = kept.div(kept[reference], axis=0) * 100.0
    own = own_success_paths(rows)
    records, units = [], []
    for method in rows["method"].unique():
        for length in sorted(rows["length"].unique()):
            at = (
                relative.xs(length, level="length")[method]
                if length in relative.index.get_level_values("length")
                else pd.Series(dtype=float)
            )
            records.append(
                {
                    "method": method,
                    "length": length,
                    "relative_path_pct": float(at.mean()),
                    "mean_path_m": float(kept.xs(length, level="length")[method].mean()) if len(at) else float("nan"),
                    "episodes_all_succeeded": int(len(at)),
                    **own.loc[(method, length)].to_dict(),
                }
            )
            units += [
                {
                    "method": method,
                    "setting": length,
                    "house": house,
                    "unit": f"{sequence}/{episode}",
                    "value": float(value),
                }
                for (house, sequence, episode), value in at.items()
            ]
    return pd.DataFrame(records), units_frame(units)


def navigation(evaluation: Evaluation, spec: NavigationSpec, lengths: list[int]) -> Outcome:
    """The table and its units, as the spec's summary asks."""
    rows = episode_rows(evaluation, spec, lengths)
    reference = cast(str, spec.reference)  # the spec check gives relative_path a reference (success needs none)
    table, units = success_table(rows) if spec.summary == "success" else relative_path_table(rows, reference)
    nav = evaluation.params.nav
    table["success_radius_m"], table["step_budget"] = nav.success_radius_m, nav.step_budget
    table["distance_type"] = rows["distance_type"].iloc[0]
    return Outcome(table, units)
