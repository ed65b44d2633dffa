"""Inference loads each trained network's head alone, with plain torch: the same function as the Lightning module
that trained it, and an evaluation that never imports Lightning."""

import subprocess
import sys

import pytest
import torch

from ptm.errors import InputError
from ptm.experiments.factory import NETWORKS
from ptm.io import ArtifactError
from ptm.learn.modules import PairModule, PairSpec, RotationModule
from ptm.learn.store import load_weights, save_weights, weights_path
from ptm.learn.train_locator import LocatorModule
from ptm.models.trained import load_head

from .conftest import REPO, micro_cli

CLASSES = {"r": RotationModule, "locator": LocatorModule}


@pytest.mark.parametrize("network", NETWORKS)
def test_each_network_loads_as_its_head_alone_and_computes_what_its_module_computes(micro_trained, network):
    path = weights_path(micro_trained["root"], network)
    module = load_weights(path, network, CLASSES.get(network, PairModule))
    trained = load_head(path, network)
    assert not trained.head.training  # batch norm on its running statistics, as navigation needs
    assert trained.hparams == dict(module.hparams)
    weights, expected = trained.head.state_dict(), module.head.state_dict()
    assert weights.keys() == expected.keys() and all(torch.equal(weights[key], expected[key]) for key in expected)
    generator = torch.Generator().manual_seed(0)
    inputs = [torch.randn((5, *example.shape[1:]), generator=generator) for example in module.example_inputs(32)]
    if network == "r":  # the round index
        inputs[1] = torch.randint(0, trained.hparams["rounds"], (5,), generator=generator)
    with torch.no_grad():
        want = module(*inputs)
        if network == "r":  # R's module splits its five views into A's four candidates and B's front view
            got = trained.head(inputs[0][:, :4], inputs[0][:, 4], inputs[1])
        else:
            got = trained(*inputs) if network != "locator" else trained.head(*inputs)
    assert not torch.allclose(want, torch.zeros_like(want))
    assert torch.allclose(got, want, atol=1e-6)


def test_an_evaluation_on_learned_components_never_imports_lightning(micro_trained, tmp_path):
    blocked = (  # importing Lightning in this process raises
        "import sys; sys.modules['pytorch_lightning'] = None; from ptm.cli import main; "
        f"raise SystemExit(main(['evaluate', 'table5', *{micro_cli(micro_trained['root'])!r}, "
        f"'--outputs', {str(tmp_path)!r}, '--no-mlflow', '--quiet']))"
    )
    result = subprocess.run([sys.executable, "-c", blocked], cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    assert (tmp_path / "results" / "table5.csv").is_file()


def test_a_head_trained_end_to_end_or_saved_as_another_network_is_refused_by_name(tmp_path):
    path = tmp_path / "weights.pt"
    module = PairModule(
        PairSpec("c", views=8, embedding=4, hidden=8, outputs=4, pose=True, control=True, end_to_end=True)
    )
    save_weights(module, "c", dict(module.hparams), path)
    with pytest.raises(InputError, match=rf"{path}: trained end to end"):
        load_head(path, "c")
    with pytest.raises(ArtifactError, match=rf"{path}: holds network 'c', expected 'l'"):
        load_head(path, "l")
    with pytest.raises(InputError, match="encoder: no such network to navigate with"):
        load_head(path, "encoder")
