"""The MLflow model registry: every finished network, logged into its training run and registered.

A network is logged with `mlflow.pytorch.log_model` in torch.export's `pt2` format (a traced graph and its
weights; no pickle), with a `TensorSpec` signature read off the module's own example inputs, and
registered as `ptm-<network>`. Each version carries the params hash, the commit and the sha256 of the
`weights.pt` it was logged from. An evaluation run tags the digests of the weights it loaded
(`weights.<network>`), so the report finds the model versions behind each table by digest.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import torch

if TYPE_CHECKING:
    from mlflow.tracking import MlflowClient

LOG = logging.getLogger(__name__)

REGISTERED_PREFIX = "ptm-"
DIGEST_TAG = "weights_sha256"
WEIGHTS_TAG_PREFIX = "weights."  # an evaluation run's tag per network it loaded: weights.<network> = sha256


class Exportable(Protocol):
    """A module that names inputs to trace it with."""

    def example_inputs(self, view_size: int) -> tuple[torch.Tensor, ...]: ...

    def eval(self) -> Any: ...

    def __call__(self, *inputs: torch.Tensor) -> torch.Tensor: ...


@dataclass(frozen=True)
class ModelVersion:
    """One registered version: its name and number."""

    name: str
    version: str

    @property
    def uri(self) -> str:
        """What `mlflow.pytorch.load_model` takes."""
        return f"models:/{self.name}/{self.version}"


def registered_name(network: str) -> str:
    """The registry's name for a network: `ptm-<network>`."""
    return f"{REGISTERED_PREFIX}{network}"


def tensor_signature(module: Exportable, example: tuple[torch.Tensor, ...]) -> Any:
    """The module's inputs and output as TensorSpecs, the batch dimension left free (-1)."""
    from mlflow.models.signature import ModelSignature
    from mlflow.types.schema import Schema, TensorSpec

    with torch.no_grad():
        output = module.eval()(*example)

    def spec(tensor: torch.Tensor, name: str | None = None) -> TensorSpec:
        return TensorSpec(tensor.numpy().dtype, (-1, *tensor.shape[1:]), name)

    return ModelSignature(
        inputs=Schema([spec(tensor, f"input_{index}") for index, tensor in enumerate(example)]),
        outputs=Schema([spec(output)]),
    )


def register_network(
    run_id: str,
    network: str,
    module: Exportable,
    view_size: int,
    tags: Mapping[str, str],
) -> ModelVersion:
    """Log `module` into run `run_id` as a pt2 model and register it as `ptm-<network>` with `tags`."""
    import mlflow
    from mlflow.tracking import MlflowClient

    example = module.example_inputs(view_size)
    name = registered_name(network)
    with mlflow.start_run(run_id=run_id):
        info = mlflow.pytorch.log_model(
            module,
            name=network,
            serialization_format="pt2",
            input_example=example,
            signature=tensor_signature(module, example),
            registered_model_name=name,
            pip_requirements=[f"torch=={torch.__version__.split('+')[0]}"],
        )
    version = str(info.registered_model_version)
    client = MlflowClient()
    for key, value in tags.items():
        client.set_model_version_tag(name, version, key, value)
    client.update_model_version(name, version, description=version_description(network, tags))
    if "profile" in tags:  # `models:/ptm-<network>@<profile>`: the profile's latest pipeline-trained version
        client.set_registered_model_alias(name, tags["profile"], version)
    LOG.info("%s: registered as %s version %s", network, name, version)
    return ModelVersion(name, version)


def version_description(network: str, tags: Mapping[str, str]) -> str:
    """What a registered version is, from its tags: the network, the stage and profile that trained it, the
    commit and params, and the weights file it was logged from."""
    where = ", ".join(
        f"{label} {tags[key]}"
        for key, label in (
            ("stage", "stage"),
            ("profile", "profile"),
            ("git_commit", "commit"),
            ("params_hash", "params"),
        )
        if key in tags
    )
    digest = tags.get(DIGEST_TAG)
    return (
        f"ptm network {network}"
        + (f" ({where})" if where else "")
        + (f"; weights.pt sha256 {digest}" if digest else "")
    )


def weights_tags(digests: Mapping[str, str]) -> dict[str, str]:
    """An evaluation run's tags naming the weights it loaded, by network."""
    return {f"{WEIGHTS_TAG_PREFIX}{network}": digest for network, digest in digests.items()}


def versions_by_digest(client: MlflowClient, tags: Mapping[str, str]) -> dict[str, ModelVersion]:
    """For each `weights.<network>` tag of a run, the registered version logged from those weights (the
    latest, should the same weights be registered twice); networks with none are left out."""
    out = {}
    for key, digest in sorted(tags.items()):
        if not key.startswith(WEIGHTS_TAG_PREFIX):
            continue
        network = key[len(WEIGHTS_TAG_PREFIX) :]
        name = registered_name(network)
        found = client.search_model_versions(f"name = '{name}' and tags.{DIGEST_TAG} = '{digest}'")
        if found:
            latest = max(found, key=lambda version: int(version.version))
            out[network] = ModelVersion(name, str(latest.version))
    return out
