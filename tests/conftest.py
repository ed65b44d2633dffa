"""Shared fixtures: the micro profile's world, built once per test session in a temp folder."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ptm.config import Params, load_params

REPO = Path(__file__).resolve().parents[1]
os.environ.setdefault("PTM_NO_PROGRESS", "1")
if os.environ.get("PYTEST_XDIST_WORKER"):
    # two test workers share the cores: torch on one thread in each and in the verbs they start (two threads
    # each would spin against the other's)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)


class RecordingController:
    """A controller that always takes `action` and keeps every hint it is handed."""

    def __init__(self, action):
        self.action, self.hints = action, []

    def reset(self):
        pass

    def act(self, current, target, hint):
        self.hints.append(hint)
        return self.action


def micro_cli(data_dir: Path | str) -> list[str]:
    """A verb's arguments for the repository's params on the micro profile, with `data_dir` as --data."""
    return ["--params", str(REPO / "params.yaml"), "--profile", "micro", "--data", str(data_dir)]


def observe_in_test_house(params: Params, root: Path, views, components):
    """Observations at (lattice node, heading) `views` of the first test house and `components(context)`, read
    through the learned components' observer, the house's context closed after."""
    from ptm.experiments.context import HouseContext
    from ptm.sim.geometry import Pose
    from ptm.sim.house import split_houses

    context = HouseContext.open(params, root, split_houses(root, "test")[0])
    try:
        positions = context.truth.lattice.positions
        seen = [
            context.observe(Pose(float(positions[node][0]), float(positions[node][1]), theta)) for node, theta in views
        ]
        return seen, components(context)
    finally:
        context.close()


def chain_map(nodes, count: int):
    """A PTM map of the first `count` lattice `nodes` (heading 0), each joined to the next by a temporal edge."""
    from ptm.data.observations import Observation
    from ptm.memory.graph import TopoMap
    from ptm.sim.geometry import Pose

    topo = TopoMap("ptm")
    for vertex in range(count):
        topo.add_vertex(vertex, Observation(None, Pose(*nodes[vertex], 0.0)))
    for vertex in range(count - 1):
        topo.add_edge(vertex, vertex + 1, Pose(0.5, 0.0, 0.0), 0.9, "temporal")
    return topo


@pytest.fixture(scope="session")
def micro() -> Params:
    """The micro profile of the repository's params.yaml, on oracle components (memory and navigation tests)."""
    return load_params(REPO / "params.yaml", "micro", ["components=oracle"])


@pytest.fixture(scope="session")
def micro_world(tmp_path_factory: pytest.TempPathFactory, micro: Params) -> dict[str, Path]:
    """envs + render + explore + truth + calibrate of the micro profile, run through the Python API.

    `houses` are the generated train and test houses, `validation` the `val` split's, `meshes` the imported
    scenes (`world.meshes`); all are rendered and explored.
    """
    from ptm.data.explore import explore_houses
    from ptm.data.render import render_houses
    from ptm.data.truth import write_truths
    from ptm.experiments.calibrate import calibrate
    from ptm.sim.envs import generate_envs

    root = tmp_path_factory.mktemp("micro")
    dirs = {"envs": root / "envs", "obs": root / "obs", "explore": root / "explore"}
    index = generate_envs(micro, dirs["envs"], progress=False, base_dir=REPO)
    houses = index["splits"]["train"] + index["splits"]["test"]
    every = [name for names in index["splits"].values() for name in names]
    render_houses(micro, dirs["envs"], dirs["obs"], every, progress=False)
    explore_houses(micro, dirs["envs"], dirs["explore"], every, progress=False)
    write_truths(micro, root, every, workers=2, progress=False)
    calibrate(micro, root, progress=False)
    return {
        **dirs,
        "root": root,
        "houses": houses,
        "validation": index["splits"]["val"],
        "meshes": index["splits"]["mesh"],
    }


@pytest.fixture(scope="session")
def micro_learned() -> Params:
    """The micro profile with its default (learned) components."""
    return load_params(REPO / "params.yaml", "micro")


@pytest.fixture(scope="session")
def micro_trained(
    tmp_path_factory: pytest.TempPathFactory, micro_world: dict[str, Path], micro_learned: Params
) -> dict[str, Path]:
    """Every network of the micro profile trained on micro_world (MLflow on a throwaway sqlite file)."""
    from ptm.learn.train import TRAINERS, train
    from ptm.tracking.runs import tracking_at

    uri = f"sqlite:///{tmp_path_factory.mktemp('mlflow') / 'mlflow.db'}"
    with tracking_at(uri):
        summaries = {network: train(micro_learned, micro_world["root"], network) for network in TRAINERS}
    return {**micro_world, "summaries": summaries, "tracking_uri": uri}


SLOW_FIXTURES = frozenset({"micro_trained", "report"})  # trains every micro network / runs evaluations for a report
SLOW_FILES = frozenset({"test_pipeline.py"})  # a real `dvc repro` on micro


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark `slow` every test that needs a slow fixture or lives in a slow file (`pytest -m "not slow"`: the fast loop);
    tests that start worker processes, a server or a sweep carry the mark themselves. The slow files run first, so
    that with two workers (`-n 2 --dist loadfile`) one takes the micro `dvc repro` while the other runs the rest."""
    for item in items:
        if SLOW_FIXTURES & set(getattr(item, "fixturenames", ())) or item.path.name in SLOW_FILES:
            item.add_marker(pytest.mark.slow)
    items.sort(key=lambda item: item.path.name not in SLOW_FILES)  # stable: the rest keep their order
