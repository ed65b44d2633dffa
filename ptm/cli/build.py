"""The verbs that build the world's data: houses, panoramas, exploration, ground truth, the oracle's calibration."""

from __future__ import annotations

import argparse
from pathlib import Path

from ptm.cli.arguments import at_least_one, house_name_arg, split_name_arg
from ptm.cli.output import data_dirs, emit, outputs_dir
from ptm.cli.verb import Verb, no_arguments
from ptm.config import HOUSE_NAME, Params
from ptm.errors import InputError


def _envs_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mesh", type=Path, default=None, help="import this .obj mesh as a house instead")
    parser.add_argument(
        "--name", default=None, type=house_name_arg, help="house name for --mesh (default: the file's stem)"
    )
    parser.add_argument(
        "--split",
        default="test",
        type=split_name_arg,
        help="split for --mesh (train, test, or a name of its own: lowercase letters)",
    )
    parser.add_argument("--floor-z", type=float, default=None, help="floor height of --mesh (default: its lowest z)")
    parser.add_argument(
        "--up",
        default="z",
        choices=["z", "y"],
        help="which axis of --mesh points up (OBJ files often use y; default z)",
    )


def run_envs(args: argparse.Namespace, params: Params) -> str | None:
    """Generate the profile's houses, or import one mesh with --mesh."""
    from ptm.sim.envs import add_mesh_house, generate_envs

    dirs = data_dirs(args)
    if args.mesh is not None:
        name = args.name or args.mesh.stem
        if not HOUSE_NAME.fullmatch(name):
            raise InputError(
                f"{args.mesh}: house name {name!r} (the file's stem): expected letters, digits, '_' and "
                "'-' only (give one with --name)"
            )
        spec = add_mesh_house(params, dirs["envs"], args.mesh, name, args.split, args.floor_z, args.up)
        return emit({"imported": spec["name"], **spec["occupancy"]})
    index = generate_envs(params, dirs["envs"], base_dir=Path(args.params).resolve().parent)
    houses = index["houses"]
    summary = {
        "profile": params.profile,
        "houses": len(houses),
        "meshes": index.get("meshes", []),
        "mean_navigable_m2": sum(house["navigable_m2"] for house in houses) / len(houses),
        "min_free_m2": min(house["free_m2"] for house in houses),
        "regions_at_agent_radius": max(house["regions_at_agent_radius"] for house in houses),
    }
    return emit(summary, "envs", args, params)


def _houses_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--houses", nargs="*", type=house_name_arg, default=None, help="only these houses")


def _pool_arguments(parser: argparse.ArgumentParser) -> None:
    _houses_arguments(parser)
    parser.add_argument("--workers", type=at_least_one, default=None, help="pool size (default: render.workers)")


def _houses(args: argparse.Namespace) -> list[str]:
    from ptm.sim.house import all_houses

    return args.houses or all_houses(args.data)


def run_render(args: argparse.Namespace, params: Params) -> str | None:
    """Render every house's observation store (resumes; re-renders damaged chunks)."""
    from ptm.data.render import render_houses
    from ptm.io import remove_other_dirs

    dirs, houses = data_dirs(args), _houses(args)
    if not args.houses:
        remove_other_dirs(dirs["obs"], houses)
    summary = render_houses(params, dirs["envs"], dirs["obs"], houses, workers=args.workers)
    summary.update(profile=params.profile, renderer=params.camera.renderer)
    summary.pop("seconds")
    summary.pop("panoramas_per_s")
    return emit(summary, "render", args, params)


def run_explore(args: argparse.Namespace, params: Params) -> str | None:
    """Exploration sequences and expert trajectories for every house."""
    from ptm.data.explore import explore_houses
    from ptm.io import remove_other_dirs

    dirs, houses = data_dirs(args), _houses(args)
    if not args.houses:
        remove_other_dirs(dirs["explore"], houses)
    results = explore_houses(params, dirs["envs"], dirs["explore"], houses)
    rates = [result["trajectory_success"] for result in results if result["trajectory_success"] is not None]
    summary = {
        "profile": params.profile,
        "houses": len(results),
        "exploration_steps": sum(result["exploration_steps"] for result in results),
        "trajectories": sum(result["trajectories"] for result in results),
        "expert_success": sum(rates) / len(rates) if rates else None,
    }
    return emit(summary, "explore", args, params)


def _truth_arguments(parser: argparse.ArgumentParser) -> None:
    _houses_arguments(parser)
    parser.add_argument(
        "--workers", type=at_least_one, default=None, help="processes, one house each (default: one per core)"
    )


def run_truth(args: argparse.Namespace, params: Params) -> str | None:
    """Every house's geodesic and line-of-sight tables (resumes: current ones are kept)."""
    from ptm.data.truth import remove_other_truths, write_truths
    from ptm.parallel import cpu_workers

    houses = _houses(args)
    if not args.houses:
        remove_other_truths(args.data, houses)
    summary = write_truths(params, args.data, houses, workers=args.workers or cpu_workers())
    return emit({"profile": params.profile, **summary}, "truth", args, params)


def run_calibrate(args: argparse.Namespace, params: Params) -> str | None:
    """Measure the local oracle C on the training houses and fit oracle L's curve to its success."""
    from ptm.experiments.calibrate import calibrate, success_by_distance_figure
    from ptm.io import atomic_path, write_png_atomic

    result = calibrate(params, args.data)
    summary = result["summary"]
    with atomic_path(outputs_dir(args, "results") / "calibration.csv") as tmp:
        result["pairs"].to_csv(tmp, index=False)
    figure = success_by_distance_figure(result["pairs"], result["curves"])
    write_png_atomic(figure, outputs_dir(args, "results") / "calibration.png")
    metrics = {
        "pairs": summary["pairs"],
        **{f"curve_{key}": value for key, value in summary["curve"].items()},
        **{f"curve_without_hint_{key}": value for key, value in summary["curve_without_hint"].items()},
        **{f"radius_m_at_{key}": value for key, value in summary["radius_m_at_threshold"].items()},
    }
    return emit(metrics, "calibrate", args, params)


VERBS = (
    Verb(
        "envs",
        "generate train and test houses",
        """Train and test houses from seeds: rooms, corridors, doors, pybullet_data furniture and clutter,
        procedural textures (disjoint train and test banks), an occupancy grid by ray casting, each house checked to
        be one connected region at the agent's radius; then every mesh of `world.meshes` imported into its split
        (default: `scenes/apartment`, a three-room y-up OBJ with a texture atlas, in split `mesh`).

        With `--mesh FILE.obj [--up y] [--split test]`: imports any triangle mesh (metres) as a house and registers
        it in a split of the envs index; `ptm render` and `ptm explore` then take it like a generated house.

        Writes `data/envs/<house>/{house.json,occupancy.npz}`, `data/envs/textures/*.png`, `metrics/envs.json`.""",
        _envs_arguments,
        run_envs,
    ),
    Verb(
        "render",
        "render the observation stores",
        """One 360-degree cylindrical panorama per lattice position (heading 0; any heading is a column roll),
        rendered by a process pool, resumable, damaged chunks rendered again; a store is rendered again when its
        house's files, the textures its rooms name, the camera or the lattice change.

        Writes `data/obs/<house>/{index.json,lattice.npz,chunk-NNNN.npz}`, `metrics/render.json`.""",
        _pool_arguments,
        run_render,
    ),
    Verb(
        "explore",
        "exploration sequences and expert trajectories",
        """Exploration sequences (a goal in unexplored space, the optimal path to it, again) and expert trajectories
        between distant points, with true poses, noisy odometry and actions.

        Writes `data/explore/<house>/{exploration,trajectories}.parquet`, `metrics/explore.json`.""",
        _houses_arguments,
        run_explore,
    ),
    Verb(
        "truth",
        "geodesic and line-of-sight tables of every house",
        """Each house's geodesic distances and line of sight between every pair of lattice nodes (one Dijkstra per
        node), computed once in worker processes and read by every stage that asks the simulator about space;
        resumable, byte-stable, refused with a one-line error when built from another grid or spacing.

        Writes `data/truth/<house>.npz`, `metrics/truth.json`.""",
        _truth_arguments,
        run_truth,
    ),
    Verb(
        "calibrate",
        "fit oracle L's curve to the local oracle C's measured success",
        """Runs the local oracle C between pairs of exploration poses on the training houses (with and without the
        odometry hint, 30 steps, success within 0.5 m) and fits oracle L's curve to its success against distance
        (one for PTM's hinted C, one for SPTM's image-only C).

        Writes `data/calibration/oracle_l.json`, `metrics/calibrate.json`, `results/calibration.{csv,png}`.""",
        no_arguments,
        run_calibrate,
    ),
)
