"""Batch-norm statistics re-estimated on given batches (ptm.learn.norms)."""

import numpy as np
import torch
from torch import nn

from ptm.learn.norms import recalibrate_norms


def test_recalibrated_norms_hold_the_average_of_each_batch_s_statistics_and_the_module_keeps_its_mode():
    torch.manual_seed(0)
    net = nn.Sequential(nn.Linear(3, 2), nn.BatchNorm1d(2)).eval()
    batches = [torch.randn(8, 3) * scale + shift for scale, shift in ((1.0, 0.0), (2.0, 5.0), (0.5, -3.0))]
    recalibrate_norms(net, batches, net)
    # by hand: each batch's linear outputs, their means and unbiased variances, averaged over the (equal) batches
    weight, bias = net[0].weight.detach().numpy(), net[0].bias.detach().numpy()
    outputs = [batch.numpy() @ weight.T + bias for batch in batches]
    norm = net[1]
    assert np.allclose(norm.running_mean.numpy(), np.mean([out.mean(0) for out in outputs], 0), atol=1e-5)
    assert np.allclose(norm.running_var.numpy(), np.mean([out.var(0, ddof=1) for out in outputs], 0), atol=1e-4)
    assert not net.training and norm.momentum == 0.1  # back in eval mode, its momentum restored
    assert int(norm.num_batches_tracked) == len(batches)


def test_recalibration_runs_each_batch_through_the_call_given_and_leaves_a_training_module_training():
    net = nn.Sequential(nn.Linear(2, 2), nn.BatchNorm1d(2)).train()
    batches = [{"x": torch.tensor([[0.0, 1.0], [2.0, 3.0]])}, {"x": torch.tensor([[4.0, 5.0], [6.0, 9.0]])}]
    recalibrate_norms(net, batches, lambda batch: net(batch["x"]))
    assert net.training
    assert int(net[1].num_batches_tracked) == 2
