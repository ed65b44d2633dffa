"""`ptm diagnose NAME`: probes of what limits a learned part, one table entry per probe."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ptm.cli.arguments import at_least_one
from ptm.cli.verb import Choice, table_verb
from ptm.config import Params
from ptm.errors import InputError


def _pairs(args: argparse.Namespace, what: str) -> int | None:
    """--pairs, checked to be at least 1 (`what` names the unit in the error)."""
    if args.pairs is not None and args.pairs < 1:
        raise InputError(f"--pairs {args.pairs}: expected at least 1 pair per {what}")
    return args.pairs


def _sptm(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.diagnose.sptm import PAIRS_PER_SEQUENCE, sptm_diagnosis

    if args.pairs is not None and args.pairs < 2:
        raise InputError(f"--pairs {args.pairs}: expected at least 2 pairs per test-house sequence")
    return sptm_diagnosis(params, args.data, args.pairs or PAIRS_PER_SEQUENCE)


def _c_vision(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.diagnose.c_vision import vision_diagnosis
    from ptm.parallel import cpu_workers

    return vision_diagnosis(params, args.data, per_distance=_pairs(args, "house and distance"), workers=cpu_workers())


def _c_teacher(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.diagnose.c_teacher import teacher_diagnosis

    return teacher_diagnosis(params, args.data)


def _c_true_depth(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.diagnose.c_true_depth import true_depth_diagnosis
    from ptm.parallel import cpu_workers

    return true_depth_diagnosis(params, args.data, workers=cpu_workers())


def _free_space(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.diagnose.free_space import free_space_diagnosis

    return free_space_diagnosis(params, args.data)


def _target_locator(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.diagnose.target_locator import target_locator_diagnosis

    pairs = _pairs(args, "training house")
    return target_locator_diagnosis(params, args.data, **({"per_house": pairs} if pairs else {}))


def _nav_trace(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.diagnose.nav_trace import navigation_trace

    return navigation_trace(params, args.data, args.episodes, args.length)


def _l_ceiling(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.diagnose.l_ceiling import outcome_ceiling

    return outcome_ceiling(params, args.data, args.repeats)


def _r_alignment(args: argparse.Namespace, params: Params) -> dict[str, Any]:
    from ptm.diagnose.r_alignment import alignment_diagnosis, alignment_figure
    from ptm.io import write_png_atomic

    result = alignment_diagnosis(params, args.data)
    if args.plot is not None:
        write_png_atomic(alignment_figure(result), args.plot)
    return result


PROBES: dict[str, Choice] = {
    "c-teacher": Choice(
        "which of C's inputs tell the action of the local oracle C it imitates: on teacher-labelled states of the "
        "training houses, one classifier per input (delta p alone; with the ray-cast free distances around C; with "
        "those distances as a ridge reads them from the frozen embeddings), scored by agreement with the teacher on "
        "the validation house, beside C's own agreement and the commonest action's share",
        _c_teacher,
    ),
    "c-true-depth": Choice(
        "how far C would get if its views showed free space exactly: in `<data>/diagnostics/c-true-depth` (an "
        "MLflow store of its own) every cached direction embedding is followed by its view's ray-cast free "
        "distances, C is trained there as `ptm train c` trains it, and the probes of `c-vision` run on it",
        _c_true_depth,
    ),
    "c-vision": Choice(
        "does C use its images: on Table 5's test-house pairs, C as trained, shown a random place as its target, "
        "keeping its first view, without delta p, placing its target by the visual fix, SPTM's locomotion network "
        "the same ways, a blind hint follower, the local oracle C, the full-map expert (both also from the lattice "
        "node C's views are read at) and random actions; success by distance with its 95 % interval (`--pairs`: "
        "pairs per test house and distance); the pipeline runs it as the experiment `c_vision`",
        _c_vision,
    ),
    "free-space": Choice(
        "whether a linear probe on the view embeddings tells a wall ahead from free floor (ROC AUC on the training "
        "and the test houses)",
        _free_space,
    ),
    "l-ceiling": Choice(
        "what limits L: the trained C rolled out `--repeats` times on L's test-house pairs; how often the runs "
        "disagree, how well the other runs' mean predicts each run (leave-one-out ROC AUC), and L's AUC on them",
        _l_ceiling,
    ),
    "nav-trace": Choice(
        "where C fails inside navigation: PTM with the oracle L and R on the first `--episodes` episodes of each "
        "test house (maps of `--length` steps), driven by C, by C without its visual fix and by the local oracle C; "
        "goals, vertices reached, collisions per step and forward steps with a wall within 0.35 m ahead",
        _nav_trace,
    ),
    "r-alignment": Choice(
        "what limits R: on the pairs R's summary is measured on, R's error beside two estimates with nothing "
        "trained (the best roll of the cached embeddings, the best column roll of the pixels), overall and by "
        "distance band; `--plot PNG` draws the medians by band",
        _r_alignment,
    ),
    "sptm": Choice(
        "what limits SPTM's networks: on pairs drawn by SPTM's own rules from the test houses' sequences "
        "(`--pairs` per sequence), the retrieval network's ROC AUC on temporal and spatial labels and the shares "
        "above s_reach and s_local, beside a random first frame, the embeddings' cosine and two ceilings; the "
        "locomotion network's agreement with the action taken, beside a random target and the commonest action",
        _sptm,
    ),
    "target-locator": Choice(
        "how well a head of C's shape, trained on the training houses, places a target in sight within 2 m from "
        "the two panoramas, beside a constant, and the flow bearing's error (nothing trained); `--pairs`: training "
        "pairs per training house, a fifth as many per test house",
        _target_locator,
    ),
}


def _arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--pairs",
        type=int,
        default=None,
        help="c-vision: pairs per test house and distance (default: Table 5's); sptm: pairs per test-house "
        "sequence (default 400); target-locator: training pairs per training house, a fifth as many per test "
        "house (default 15000)",
    )
    parser.add_argument("--repeats", type=int, default=6, help="l-ceiling: runs of C on every pair (at least 2)")
    parser.add_argument(
        "--episodes",
        type=at_least_one,
        default=20,
        help="nav-trace: the first N fixed episodes of each test house (default 20)",
    )
    parser.add_argument(
        "--length",
        type=at_least_one,
        default=2000,
        help="nav-trace: exploration steps the map is built from (default 2000)",
    )
    parser.add_argument(
        "--plot",
        type=Path,
        default=None,
        help="r-alignment: also write a PNG of the median errors by distance band here",
    )


VERBS = (
    table_verb(
        "diagnose",
        "what limits a learned network (prints JSON)",
        "Probes of what limits a learned part, each replacing an input or comparing with a trivial rule; each "
        "prints one JSON object:",
        PROBES,
        _arguments,
    ),
)
