"""MLflow's model registry: every micro network trained is registered from its own weights file, and an
evaluation's run names the versions behind its table (MLflow's own sqlite store, no mocks)."""

import hashlib

import mlflow
import mlflow.pytorch
import pytest
import torch
from mlflow.tracking import MlflowClient

from ptm.cli import main
from ptm.experiments.factory import NETWORKS
from ptm.learn.modules import PairModule, RotationModule
from ptm.learn.store import load_weights, weights_path
from ptm.learn.train_locator import LocatorModule
from ptm.models.networks import ViewEncoder
from ptm.tracking.models import register_network, versions_by_digest

from .conftest import micro_cli

CLASSES = {"encoder": ViewEncoder, "r": RotationModule, "locator": LocatorModule}
REGISTERED = ("encoder", *NETWORKS)


@pytest.mark.parametrize("network", REGISTERED)
def test_each_network_is_registered_from_its_weights_and_loads_back_as_the_same_function(
    micro_learned, micro_trained, network
):
    root, client = micro_trained["root"], MlflowClient(tracking_uri=micro_trained["tracking_uri"])
    path = weights_path(root, network)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    versions = [  # the evaluation test below registers a decoy version too
        version
        for version in client.search_model_versions(f"name = 'ptm-{network}'")
        if version.tags.get("stage") == f"train@{network}"
    ]
    assert len(versions) == 1
    tags = versions[0].tags
    assert tags["weights_sha256"] == digest
    assert tags["params_hash"] == micro_learned.section_hash()
    assert tags["stage"] == f"train@{network}"
    run = client.get_run(versions[0].run_id)
    assert run.data.tags["stage"] == f"train@{network}"  # logged into the network's training run
    aliased = client.get_model_version_by_alias(f"ptm-{network}", "micro")  # the profile's alias names it
    assert aliased.version == versions[0].version
    assert aliased.description.startswith(f"ptm network {network} (stage train@{network}, profile micro, commit ")
    assert aliased.description.endswith(f"; weights.pt sha256 {digest}")

    module = load_weights(path, network, CLASSES.get(network, PairModule))
    mlflow.set_tracking_uri(micro_trained["tracking_uri"])
    loaded = mlflow.pytorch.load_model(f"models:/ptm-{network}/{versions[0].version}")
    generator = torch.Generator().manual_seed(0)
    inputs = []
    for example in module.example_inputs(micro_learned.camera.view_size):
        shape = (5, *example.shape[1:])  # another batch size than the traced one
        if example.dtype == torch.uint8:
            inputs.append(torch.randint(0, 256, shape, generator=generator, dtype=torch.uint8))
        elif example.dtype == torch.long:
            inputs.append(torch.randint(0, micro_learned.networks.r_rounds, shape, generator=generator))
        else:
            inputs.append(torch.randn(shape, generator=generator))
    with torch.no_grad():
        expected, got = module(*inputs), loaded(*inputs)
    assert got.shape == expected.shape
    assert torch.allclose(got, expected, atol=1e-5)
    assert not torch.allclose(expected, torch.zeros_like(expected))


def test_an_evaluation_run_names_the_model_versions_it_used(micro_learned, micro_trained, tmp_path, monkeypatch):
    uri = micro_trained["tracking_uri"]
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    root = micro_trained["root"]
    client = MlflowClient(tracking_uri=uri)
    mlflow.set_tracking_uri(uri)
    decoy = load_weights(weights_path(root, "c"), "c", PairModule)
    with torch.no_grad():
        next(decoy.parameters()).add_(1.0)
    with mlflow.start_run() as run:  # a later version of C from other weights: the report must not name it
        pass
    register_network(run.info.run_id, "c", decoy, micro_learned.camera.view_size, {"weights_sha256": "0" * 64})
    assert main(["evaluate", "table5", *micro_cli(root), "--outputs", str(tmp_path)]) == 0
    runs = client.search_runs(
        [client.get_experiment_by_name("ptm").experiment_id],
        filter_string="tags.stage = 'evaluate@table5'",
        order_by=["attributes.start_time DESC"],
    )
    found = versions_by_digest(client, runs[0].data.tags)
    assert sorted(found) == sorted(REGISTERED)
    assert len(client.search_model_versions("name = 'ptm-c'")) == 2 and found["c"].version == "1"
    for network, version in found.items():
        registered = client.get_model_version(f"ptm-{network}", version.version)
        assert registered.tags["weights_sha256"] == hashlib.sha256(weights_path(root, network).read_bytes()).hexdigest()
    assert main(["report", *micro_cli(root), "--out", str(tmp_path / "reports")]) == 0
    markdown = (tmp_path / "reports" / "report.md").read_text()
    table5 = markdown[markdown.index("## Table 5") :]
    line = next(line for line in table5.splitlines() if line.startswith("Models ("))
    assert all(f"`models:/ptm-{network}/{found[network].version}`" in line for network in REGISTERED), line
