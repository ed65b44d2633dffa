"""`ptm diagnose c-true-depth`: C trained and probed, in a scratch folder, on views that carry their exact
free distances."""

import math

import numpy as np
import pytest
from mlflow.tracking import MlflowClient

from ptm.data.truth import load_truths
from ptm.diagnose.c_true_depth import true_depth_diagnosis
from ptm.experiments.control_probes import C_PROBES, DISTANCES_M
from ptm.io import read_npz, sha256_file
from ptm.learn.modules import PairModule
from ptm.learn.store import embedding_path, load_weights, weights_path
from ptm.sim.house import split_houses
from ptm.sim.occupancy import OccupancyGrid


def _marched_free_distance(grid: OccupancyGrid, x: float, y: float, heading: float, max_m: float) -> float:
    """Metres to the first cell that is not free floor, marched by hand in tenth-of-a-cell steps."""
    step, reached = grid.resolution / 10, 0.0
    rows, cols = grid.shape
    while reached + step <= max_m:
        row, col = (
            int(value)
            for value in grid.cell_of(
                x + math.cos(heading) * (reached + step), y + math.sin(heading) * (reached + step)
            )
        )
        if not (0 <= row < rows and 0 <= col < cols and grid.free[row, col]):
            break
        reached += step
    return reached


def _versions(uri: str, name: str) -> int:
    return len(MlflowClient(tracking_uri=uri).search_model_versions(f"name='{name}'"))


def test_c_trained_on_exact_free_distances_reads_them_the_same_way_twice_and_leaves_the_pipeline_s_c_alone(
    micro_learned, micro_trained, tmp_path, monkeypatch
):
    root, scratch = micro_trained["root"], tmp_path / "scratch"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", micro_trained["tracking_uri"])  # the store the pipeline's runs went to
    networks, camera = micro_learned.networks, micro_learned.camera
    c_weights = sha256_file(weights_path(root, "c"))
    registered = _versions(micro_trained["tracking_uri"], "ptm-c")

    result = true_depth_diagnosis(micro_learned, root, scratch=scratch)

    width, bins = networks.embedding, networks.encoder_depth_bins
    house = split_houses(root, "test")[0]
    source = read_npz(embedding_path(root, house))["embeddings"]
    wide = read_npz(embedding_path(scratch, house))["embeddings"]
    assert wide.shape == (*source.shape[:2], width + bins)
    assert np.array_equal(wide[..., :width], source)
    (truth,) = load_truths(micro_learned, root, [house])
    fov, headings = math.radians(camera.view_fov_deg), source.shape[1]
    for node, front in ((0, 0), (len(truth.lattice.positions) // 2, headings // 3)):
        x, y = truth.lattice.positions[node]
        for k in range(bins):  # bearings from the view's left edge to its right
            bearing = 2 * math.pi * front / headings + fov / 2 - fov * (k + 0.5) / bins
            marched = _marched_free_distance(truth.grid, x, y, bearing, networks.encoder_depth_max_m)
            read = math.exp(float(wide[node, front, width + k]))
            assert abs(read - max(marched, 0.1)) <= truth.grid.resolution / 2 + 0.01, (node, front, k)

    scratch_c = load_weights(weights_path(scratch, "c"), "c", PairModule)
    assert scratch_c.hparams.embedding == width + bins and scratch_c.hparams.depth == 1.0
    assert sha256_file(weights_path(root, "c")) == c_weights
    assert _versions(micro_trained["tracking_uri"], "ptm-c") == registered
    assert _versions(f"sqlite:///{scratch / 'mlflow.db'}", "ptm-c") == 1
    assert result["c_depth_weight"] == 1.0 and result["raw_views"] == networks.c_raw_views
    again = tmp_path / "again"  # the same seed in another folder: the same C, byte for byte
    assert true_depth_diagnosis(micro_learned, root, scratch=again)["c"] == result["c"]
    assert sha256_file(weights_path(again, "c")) == sha256_file(weights_path(scratch, "c"))
    for probe in C_PROBES:
        for distance in DISTANCES_M:
            key = f"{distance:g}"
            assert 0.0 <= result[probe][key] <= 100.0 and result[probe][f"{key}_pairs"] > 0, (probe, key)


def test_a_scratch_folder_holding_a_folder_of_its_own_where_a_link_goes_is_refused_by_name(tmp_path):
    from ptm.diagnose.c_true_depth import LINKED, link_inputs
    from ptm.errors import InputError

    for name in LINKED:
        (tmp_path / "data" / name).mkdir(parents=True)
    kept = tmp_path / "scratch" / "explore" / "sequence.npz"
    kept.parent.mkdir(parents=True)
    kept.write_bytes(b"not ours")
    with pytest.raises(InputError, match=r"scratch/explore: a folder or file of its own"):
        link_inputs(tmp_path / "data", tmp_path / "scratch")
    assert kept.read_bytes() == b"not ours"
    link_inputs(tmp_path / "data", tmp_path / "other")  # a fresh folder: every input linked, twice over
    link_inputs(tmp_path / "data", tmp_path / "other")
    assert all((tmp_path / "other" / name).resolve() == (tmp_path / "data" / name).resolve() for name in LINKED)
