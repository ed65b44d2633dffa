"""`ptm bench heads`: each trained head's widths, its float32 copy, and ratios of the costs it reports."""

import numpy as np
import torch

from ptm.bench.heads import bench_heads, cast_head
from ptm.learn.modules import PairModule, RotationModule
from ptm.learn.store import load_weights, weights_path
from ptm.models.networks import FoldedHead


def test_each_head_reports_its_widths_and_ratios_of_its_own_costs(micro_trained):
    root = micro_trained["root"]
    result = bench_heads(root, batches=(1, 8), seconds=0.02)
    assert set(result) == {"l", "r", "c"}
    for name, module_class in (("l", PairModule), ("r", RotationModule), ("c", PairModule)):
        module = load_weights(weights_path(root, name), name, module_class)
        linears = [module.head.first, *(layer for layer in module.head.rest if isinstance(layer, torch.nn.Linear))]
        assert result[name]["widths"] == [linears[0].in_features, *(layer.out_features for layer in linears)]
        costs = result[name]["us_per_row"]
        assert all(costs[width][batch] > 0 for width in ("float64", "float32") for batch in (1, 8))
        for width in ("float64", "float32"):
            assert result[name]["batched_over_single"][width] == round(costs[width][8] / costs[width][1], 3)
        assert result[name]["float32_over_float64"][1] == round(costs["float32"][1] / costs["float64"][1], 3)


def test_the_float32_copy_answers_as_the_float64_head_and_leaves_it_float64(micro_trained):
    module = load_weights(weights_path(micro_trained["root"], "r"), "r", RotationModule).eval()
    head = FoldedHead(module.head.first, module.head.rest)
    rows = np.random.default_rng(1).normal(size=(5, head.layers[0][0].shape[0]))
    single = cast_head(head, np.float32)
    assert all(weight.dtype == np.float32 for weight, _ in single.layers)
    assert all(weight.dtype == np.float64 for weight, _ in head.layers)
    np.testing.assert_allclose(single(rows.astype(np.float32)), head(rows), rtol=1e-3, atol=1e-3)
