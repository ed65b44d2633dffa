"""SPTM's networks with encoders of their own (`networks.sptm.encoder: own`): trained end to end on pixels,
their caches worked out again from the panoramas by hand, and navigation reading those rows, not the shared
encoder's."""

import math
import shutil

import numpy as np
import pytest
import torch

from ptm.config import load_params
from tests.conftest import REPO, observe_in_test_house


@pytest.fixture(scope="module")
def own_sptm(micro_trained, tmp_path_factory):
    """A copy of the micro data with SPTM's two networks trained again through encoders of their own."""
    from ptm.learn.train import train
    from ptm.tracking.runs import tracking_at

    root = tmp_path_factory.mktemp("own_sptm") / "data"
    shutil.copytree(micro_trained["root"], root)
    params = load_params(REPO / "params.yaml", "micro", ["networks.sptm.encoder=own"])
    uri = f"sqlite:///{tmp_path_factory.mktemp('mlflow') / 'mlflow.db'}"  # not the session's registry
    with tracking_at(uri):
        summaries = {network: train(params, root, network) for network in ("sptm_retrieval", "sptm_locomotion")}
    return {"root": root, "params": params, "summaries": summaries}


def test_each_network_caches_the_houses_it_navigates_through_its_own_trained_encoder(own_sptm, micro_trained):
    from ptm.data.obs_store import ObservationStore
    from ptm.learn.modules import PairModule
    from ptm.learn.store import embedding_tables, load_weights, own_embedding_path, weights_path
    from ptm.sim.camera import ViewCutter, roll
    from ptm.sim.house import split_houses

    root, params = own_sptm["root"], own_sptm["params"]
    bins = params.networks.heading_bins
    navigated = split_houses(root, "val") + split_houses(root, "test") + split_houses(root, "mesh")
    for network in ("sptm_retrieval", "sptm_locomotion"):
        assert own_sptm["summaries"][network]["own_encoder"] is True
        assert all(own_embedding_path(root, network, name).is_file() for name in navigated), network
        assert not any(own_embedding_path(root, network, name).exists() for name in split_houses(root, "train"))
        module = load_weights(weights_path(root, network), network, PairModule)
        shared = load_weights(weights_path(micro_trained["root"], "encoder"), "encoder", type(module.encoder))
        name = split_houses(root, "test")[0]
        store = ObservationStore.open(root / "obs" / name)
        cached = np.load(own_embedding_path(root, network, name))["embeddings"]
        cutter = ViewCutter(params.camera)
        for node, direction in ((0, 0), (3, 5), (len(cached) - 1, bins - 1)):
            view = cutter.front(roll(store.panorama(node), 2 * math.pi * direction / bins))
            pixels = torch.from_numpy(np.ascontiguousarray(view.transpose(2, 0, 1)))[None]
            with torch.no_grad():
                own, before = module.encoder.eval()(pixels)[0].numpy(), shared(pixels)[0].numpy()
            assert cached[node, direction].astype(np.float32) == pytest.approx(own, abs=2e-3 * float(np.abs(own).max()))
            assert not np.allclose(own, before, atol=1e-3)  # trained on: no longer the shared encoder it started from
        shared_row = embedding_tables(params, root, [name])[name].embeddings[3, 5].astype(np.float32)
        assert not np.allclose(cached[3, 5].astype(np.float32), shared_row, atol=1e-2)


def test_navigation_scores_sptm_on_its_own_rows_as_the_trained_module_does(own_sptm):
    from ptm.learn.modules import PairModule
    from ptm.learn.store import load_weights, weights_path
    from ptm.models.learned import LearnedController, LearnedReachability

    root, params = own_sptm["root"], own_sptm["params"]
    (query, target), (reach, control) = observe_in_test_house(
        params, root, [(4, 0.3), (4, 2.0)], lambda context: (context.reach(sptm=True), context.controller(sptm=True))
    )
    assert isinstance(reach, LearnedReachability) and isinstance(control, LearnedController)
    for network in ("sptm_retrieval", "sptm_locomotion"):
        assert set(query.own_embeddings) == {"sptm_retrieval", "sptm_locomotion"}
        module = load_weights(weights_path(root, network), network, PairModule).eval()
        rows = torch.from_numpy(
            np.stack([query.own_embeddings[network][0], target.own_embeddings[network][0]]).astype(np.float32)
        )[None]
        with torch.no_grad():  # the module's head on the two front views of its own cache
            expected = module._head_logits(rows, None)[0].numpy().astype(np.float64)
        if network == "sptm_retrieval":
            assert reach.logits(query, [target])[0] == pytest.approx(expected[0], abs=1e-4)
        else:
            assert control.logits(query, target, None) == pytest.approx(expected[:3], abs=1e-4)


def test_a_cache_from_other_weights_is_refused_with_the_command_that_writes_it(own_sptm, tmp_path):
    from ptm.io import ArtifactError
    from ptm.learn.store import own_embedding_path, own_embedding_table
    from ptm.sim.house import split_houses

    root = tmp_path / "data"
    shutil.copytree(own_sptm["root"], root, symlinks=True)
    name = split_houses(root, "test")[0]
    stale = np.load(own_embedding_path(root, "sptm_retrieval", name))
    np.savez(own_embedding_path(root, "sptm_retrieval", name), **{**stale, "encoder_sha256": np.array("0" * 64)})
    with pytest.raises(ArtifactError, match="run `ptm train sptm_retrieval`"):
        own_embedding_table(root, "sptm_retrieval", name)
    own_embedding_path(root, "sptm_locomotion", name).unlink()
    with pytest.raises(ArtifactError, match="no such cache.*ptm train sptm_locomotion"):
        own_embedding_table(root, "sptm_locomotion", name)
