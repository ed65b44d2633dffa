import numpy as np
import torch

from ptm.data.observations import Observation
from ptm.learn.modules import PairModule
from ptm.models.learned import LearnedReachability
from ptm.bench.localize import naive_scores
from ptm.sim.geometry import Pose


def _observations(count: int, bins: int, dim: int, seed: int) -> list[Observation]:
    rng = np.random.default_rng(seed)
    return [Observation(None, Pose(0.0, 0.0, 0.0), rng.normal(size=(bins, dim)).astype(np.float16))
            for _ in range(count)]


def test_factorized_localization_equals_the_whole_network_on_every_pair():
    torch.manual_seed(0)
    module = PairModule("l", views=4, embedding=16, hidden=32, outputs=1).eval()
    query, *vertices = _observations(38, bins=16, dim=16, seed=1)
    naive = naive_scores(module, query, vertices, batch=10)
    reach = LearnedReachability(module)
    fast = reach.scores(query, vertices)
    assert fast.shape == (37,)
    assert np.allclose(naive, fast, atol=1e-5)
    assert naive.std() > 0  # the vertices really score differently
    grown = reach.scores(query, vertices + _observations(3, 16, 16, seed=2))  # a growing candidate list
    assert np.allclose(grown[:37], fast, atol=1e-6) and len(grown) == 40


def test_reachability_is_a_probability_per_pair():
    module = PairModule("l", views=4, embedding=8, hidden=8, outputs=1).eval()
    query, *vertices = _observations(4, bins=8, dim=8, seed=3)
    out = LearnedReachability(module).scores(query, vertices)
    assert out.shape == (3,) and ((out > 0) & (out < 1)).all()
