"""`ptm truth`: every house's geodesic and line-of-sight tables, computed once and kept (`data/truth/`).

Every stage that opens a house for oracles or metrics (calibrate, the evaluations, the sweeps, `ptm
show map`) loads them instead of running one Dijkstra per lattice node again (about 7 s per tiny
house, in every process). A house whose file was built from the same grid and spacing is skipped, so
an interrupted run resumes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from tqdm import tqdm

from ptm.config import Params
from ptm.data.ground_truth import GroundTruth, truth_path, truth_source
from ptm.data.lattice import Lattice, build_lattice
from ptm.data.obs_store import ObservationStore
from ptm.io import ArtifactError
from ptm.parallel import fan_out
from ptm.progress import quiet
from ptm.sim.house import load_house
from ptm.sim.occupancy import OccupancyGrid


def load_truth(
    params: Params, data_dir: Path, house: str, spec: dict[str, Any], grid: OccupancyGrid, lattice: Lattice
) -> GroundTruth:
    """A house's tables as `ptm truth` wrote them (a clear error when missing or built from another grid)."""
    return GroundTruth.load(
        truth_path(data_dir, house), grid, lattice, truth_source(spec, params.render.lattice_spacing_m)
    )


def load_truths(params: Params, data_dir: Path, houses: list[str]) -> list[GroundTruth]:
    """`load_truth` of each of `houses`, on the lattice of its observation store."""
    out = []
    for name in houses:
        spec, grid = load_house(Path(data_dir) / "envs", name)
        lattice = ObservationStore.open(Path(data_dir) / "obs" / name).lattice
        out.append(load_truth(params, data_dir, name, spec, grid, lattice))
    return out


def house_truth(params: Params, data_dir: Path, house: str) -> tuple[str, int, bool]:
    """Build and write one house's tables unless they are current: (house, lattice nodes, built now)."""
    spacing = params.render.lattice_spacing_m
    spec, grid = load_house(Path(data_dir) / "envs", house)
    lattice, source, path = build_lattice(grid, spacing), truth_source(spec, spacing), truth_path(data_dir, house)
    try:
        load_truth(params, data_dir, house, spec, grid, lattice)
        return house, len(lattice), False
    except ArtifactError:
        pass  # missing, stale or damaged: built below
    GroundTruth.build(grid, lattice).save(path, source)
    return house, len(lattice), True


def write_truths(
    params: Params, data_dir: Path, houses: list[str], workers: int = 1, progress: bool = True
) -> dict[str, Any]:
    """Every house's tables, `workers` houses at a time; counts of nodes and of houses built now."""
    results = []
    with tqdm(total=len(houses), desc="truth", unit="house", disable=not progress or quiet()) as bar:
        if workers <= 1 or len(houses) <= 1:
            for house in houses:
                results.append(house_truth(params, data_dir, house))
                bar.update()
        else:
            calls = [(params, data_dir, house) for house in houses]
            for _, result in fan_out(house_truth, calls, workers, ["ptm.data.truth"], 1, backend=params.parallel):
                results.append(result)
                bar.update()
    return {
        "houses": len(results),
        "lattice_nodes": sum(nodes for _, nodes, _ in results),
        "built": sum(built for *_, built in results),
    }


def remove_other_truths(data_dir: Path, houses: list[str]) -> list[str]:
    """Delete the tables of houses no longer in the data directory; the names removed."""
    folder = Path(data_dir) / "truth"
    stale = sorted(path for path in folder.glob("*.npz") if path.stem not in houses) if folder.is_dir() else []
    for path in stale:
        path.unlink()
    return [path.stem for path in stale]
