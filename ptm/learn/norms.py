"""Batch-norm statistics re-estimated on given batches (torch's `update_bn`), for modules that act in eval mode.

A batch norm's running statistics are an exponential average over the training batches (momentum 0.1), so
after a few dozen updates they still lag the weights they normalise: a micro C trained by imitation agreed
with its teacher on 55 to 75 % of its own labels with batch statistics and on 26 to 39 % with its running
ones, always turning. Re-estimating them as the plain average over the training data once the weights stop
moving makes the two agree (docs/choices.md).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from torch import nn
from torch.optim.swa_utils import update_bn


class _Calling(nn.Module):
    """`module` run on one batch object through `call`: the single-input model `update_bn` expects."""

    def __init__(self, module: nn.Module, call: Callable[[Any], Any]) -> None:
        super().__init__()
        self.module, self.call = module, call
        self.train(module.training)  # update_bn restores the wrapper's mode, so the module keeps its own

    def forward(self, batch: Any) -> Any:
        """The module's output on `batch`."""
        return self.call(batch)


def recalibrate_norms(module: nn.Module, batches: Iterable[Any], call: Callable[[Any], Any]) -> None:
    """Set `module`'s batch-norm running statistics to their averages over `batches`, each run through `call`
    in training mode without gradients; the module keeps its mode."""
    update_bn(batches, _Calling(module, call))
