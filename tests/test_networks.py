import torch

from ptm.models.networks import FactorizedReachability, ReachabilityNet


def test_factorized_localization_equals_the_whole_network_on_every_pair():
    torch.manual_seed(0)
    net = ReachabilityNet(views=4, embedding=64, width=8, hidden=32).eval()
    vertices = torch.randint(0, 256, (37, 4, 3, 32, 32), dtype=torch.uint8)
    query = torch.randint(0, 256, (4, 3, 32, 32), dtype=torch.uint8)
    with torch.no_grad():
        naive = net(query.unsqueeze(0).expand(37, -1, -1, -1, -1), vertices)
    fast = FactorizedReachability(net, vertices, batch=10).scores(query)
    assert fast.shape == (37,)
    assert torch.allclose(naive, fast, atol=1e-6)
    assert naive.std() > 0  # the vertices really score differently


def test_reachability_is_a_probability_per_pair():
    net = ReachabilityNet(views=4, embedding=16, width=4, hidden=8).eval()
    a = torch.randint(0, 256, (3, 4, 3, 32, 32), dtype=torch.uint8)
    with torch.no_grad():
        out = net(a, a.flip(0))
    assert out.shape == (3,) and ((out > 0) & (out < 1)).all()
