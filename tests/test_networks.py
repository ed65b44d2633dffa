import numpy as np
import pytest
import torch

from ptm.bench.localize import naive_scores
from ptm.data.observations import Observation
from ptm.learn.modules import PairModule, PairSpec
from ptm.models.learned import LearnedReachability, alignment_parts, alignment_rows
from ptm.sim.geometry import Pose


def _observations(count: int, bins: int, dim: int, seed: int) -> list[Observation]:
    rng = np.random.default_rng(seed)
    return [
        Observation(None, Pose(0.0, 0.0, 0.0), rng.normal(size=(bins, dim)).astype(np.float16)) for _ in range(count)
    ]


@pytest.mark.parametrize("compare", [False, True])
def test_factorized_localization_equals_the_whole_network_on_every_pair(compare):
    torch.manual_seed(0)
    module = PairModule(PairSpec("l", views=4, embedding=16, hidden=32, outputs=1, compare=compare)).eval()
    query, *vertices = _observations(38, bins=16, dim=16, seed=1)
    naive = naive_scores(module, query, vertices, batch=10)
    reach = LearnedReachability(module)
    fast = reach.scores(query, vertices)
    assert fast.shape == (37,)
    assert np.allclose(naive, fast, atol=1e-5)
    assert naive.std() > 0  # the vertices really score differently
    grown = reach.scores(query, vertices + _observations(3, 16, 16, seed=2))  # a growing candidate list
    assert np.allclose(grown[:37], fast, atol=1e-6) and len(grown) == 40


def test_siamese_features_are_both_views_their_product_and_their_distance():
    from ptm.models.networks import siamese_features

    a, b = torch.tensor([[1.0, 2.0]]), torch.tensor([[3.0, -1.0]])
    assert siamese_features(a, b).tolist() == [[1.0, 2.0, 3.0, -1.0, 3.0, -2.0, 2.0, 3.0]]


def test_sptm_s_siamese_retrieval_scores_as_its_whole_network_on_every_pair():
    torch.manual_seed(0)
    module = PairModule(PairSpec("sptm_retrieval", views=1, embedding=16, hidden=32, outputs=1, siamese=True)).eval()
    query, *vertices = _observations(21, bins=16, dim=16, seed=3)
    with torch.no_grad():  # the front view (entry 0) of each, through the torch module
        front = torch.tensor(np.stack([obs.embedding[:1] for obs in vertices]).astype(np.float32))
        pairs = torch.cat([torch.tensor(query.embedding[:1].astype(np.float32)).expand(20, 1, 16), front], dim=1)
        whole = torch.sigmoid(module(pairs)[:, 0]).numpy()
    reach = LearnedReachability(module)
    assert np.allclose(reach.scores(query, vertices), whole, atol=1e-5) and whole.std() > 0
    assert np.allclose(reach.scores(query, tuple(vertices)), whole, atol=1e-5)  # a kept tuple: its views kept


def test_comparison_l_sees_a_panorama_the_same_whatever_its_heading():
    torch.manual_seed(0)
    module = PairModule(PairSpec("l", views=4, embedding=16, hidden=32, outputs=1, compare=True)).eval()
    query, vertex, other = _observations(3, bins=16, dim=16, seed=5)
    turned = Observation(None, Pose(0.0, 0.0, 1.0), np.roll(vertex.embedding, 4, axis=0))  # a quarter turn
    scores = LearnedReachability(module).scores(query, [vertex, turned, other])
    assert scores[0] == pytest.approx(scores[1], abs=1e-6)
    assert abs(scores[0] - scores[2]) > 1e-4  # another panorama scores differently


@pytest.mark.parametrize("compare", [False, True])
def test_a_kept_candidate_tuple_scores_as_a_fresh_list_of_it_does(compare):
    module = PairModule(PairSpec("l", views=4, embedding=8, hidden=8, outputs=1, compare=compare)).eval()
    query, *others = _observations(7, bins=8, dim=8, seed=6)
    first, second = tuple(others[:3]), tuple(others[3:])
    reach, fresh = LearnedReachability(module), LearnedReachability(module)
    for candidates in (first, first, second, first):
        assert np.array_equal(reach.scores(query, candidates), fresh.scores(query, list(candidates)))


@pytest.mark.parametrize("compare", [False, True])
def test_a_kept_tuple_answers_a_query_seen_before_without_a_pass_and_a_new_one_afresh(compare):
    module = PairModule(PairSpec("l", views=4, embedding=8, hidden=8, outputs=1, compare=compare)).eval()
    first_query, second_query, *others = _observations(8, bins=8, dim=8, seed=7)
    same_views = Observation(None, Pose(1.0, 0.0, 0.0), first_query.embedding.copy())  # another pose, one cache row
    candidates = tuple(others)
    reach, fresh = LearnedReachability(module), LearnedReachability(module)
    passes, after_first = [], reach.head._after_first  # every pass of either path runs the layers after the first
    reach.head._after_first = lambda hidden: passes.append(len(hidden)) or after_first(hidden)
    for query in (first_query, second_query, same_views, first_query, second_query):
        scores = reach.scores(query, candidates)
        assert np.array_equal(scores, fresh.scores(query, list(candidates)))
        scores[:] = 0.0  # what a caller does with its answer does not reach the kept one
    assert len(passes) == 2
    shorter = tuple(others[:4])  # another tuple: its own scores, from a pass of its own
    assert np.array_equal(reach.scores(first_query, shorter), fresh.scores(first_query, list(shorter)))
    assert len(passes) == 3


def test_a_candidate_asking_about_the_others_scores_as_a_stranger_with_its_views_does():
    module = PairModule(PairSpec("l", views=4, embedding=8, hidden=8, outputs=1, compare=True)).eval()
    observations = _observations(6, bins=8, dim=8, seed=8)
    reach = LearnedReachability(module)
    reach.scores(observations[0], observations[1:])  # every other observation's descriptor is kept now
    stranger = Observation(None, Pose(1.0, 0.0, 0.0), observations[2].embedding.copy())
    others = observations[:2] + observations[3:]
    assert np.array_equal(reach.scores(observations[2], others), reach.scores(stranger, others))


def test_reachability_is_a_probability_per_pair():
    module = PairModule(PairSpec("l", views=4, embedding=8, hidden=8, outputs=1)).eval()
    query, *vertices = _observations(4, bins=8, dim=8, seed=3)
    out = LearnedReachability(module).scores(query, vertices)
    assert out.shape == (3,) and ((out > 0) & (out < 1)).all()


@pytest.mark.parametrize("matched", [1, 4])
def test_folded_heads_act_as_the_torch_modules_do(matched):
    from ptm.learn.modules import RotationModule, RotationSpec
    from ptm.models.components import PoseHint
    from ptm.models.inputs import round_offsets
    from ptm.models.learned import LearnedController, LearnedRotation

    torch.manual_seed(0)
    controller = PairModule(PairSpec("c", views=4, embedding=16, hidden=32, outputs=4, pose=True))
    rotation = RotationModule(RotationSpec(embedding=16, hidden=32, rounds=2, bins=16, matched_views=matched))
    for module in (controller, rotation):  # batch norm with statistics of its own, as after training
        for norm in (m for m in module.modules() if isinstance(m, torch.nn.BatchNorm1d)):
            norm.running_mean.normal_()
            norm.running_var.uniform_(0.5, 2.0)
        module.eval()
    observations = _observations(12, bins=16, dim=16, seed=4)
    act = LearnedController(controller)
    for now, target in zip(observations[::2], observations[1::2]):
        hint = PoseHint(0.7, 2.0)
        views = torch.from_numpy(
            np.concatenate([now.embedding[[0, 12, 8, 4]], target.embedding[[0, 12, 8, 4]]]).astype(np.float32)
        ).unsqueeze(0)
        with torch.no_grad():
            expected = controller(views, torch.tensor([[np.cos(0.7), np.sin(0.7), 2.0]], dtype=torch.float32))
        assert int(act.act(now, target, hint)) == int(expected[0, :3].argmax())
    learned = LearnedRotation(rotation)
    pairs = list(zip(observations[::2], observations[1::2]))
    turns = np.arange(matched) * (16 // matched)  # B's matched views, each against A's candidates turned as far
    for (a, b), estimate in zip(pairs, learned.rotations(pairs)):
        centre = 0
        for round_index in range(2):
            candidates = centre + round_offsets(round_index, 16)
            with torch.no_grad():
                logits = sum(
                    rotation.head(
                        torch.from_numpy(a.embedding[(candidates + turn) % 16].astype(np.float32)).unsqueeze(0),
                        torch.from_numpy(b.embedding[[turn]].astype(np.float32)),
                        torch.tensor([round_index]),
                    )
                    for turn in turns
                )
            centre = int(candidates[int(logits.argmax())])
        assert np.isclose(np.cos(estimate), np.cos(2 * np.pi * centre / 16))


def test_a_sampling_controller_draws_from_its_softmax_seeded_by_the_episode_start():
    from ptm.models.learned import LearnedController

    torch.manual_seed(0)
    controller = PairModule(PairSpec("c", views=4, embedding=16, hidden=32, outputs=4, pose=True)).eval()
    now, target = _observations(2, bins=16, dim=16, seed=5)
    views = torch.from_numpy(
        np.concatenate([now.embedding[[0, 12, 8, 4]], target.embedding[[0, 12, 8, 4]]]).astype(np.float32)
    ).unsqueeze(0)
    with torch.no_grad():
        probabilities = torch.softmax(controller(views, torch.zeros(1, 3))[0, :3].double(), 0).numpy()
    sampling = LearnedController(controller, sampled=True, seed=3)

    def episode(start: Pose, steps: int = 3000) -> np.ndarray:
        sampling.reset()
        first = Observation(None, start, now.embedding)
        return np.array([int(sampling.act(first, target, None)) for _ in range(steps)])

    drawn = episode(Pose(1.0, 2.0, 0.5))
    library = np.random.default_rng([3, 1000, 2000, 500])  # seed, then the start in mm and mrad
    assert (drawn == [library.choice(3, p=probabilities) for _ in range(len(drawn))]).all()  # numpy's own draws
    frequencies = np.bincount(drawn, minlength=3) / len(drawn)
    assert np.abs(frequencies - probabilities).max() < 0.03, (frequencies, probabilities)
    assert (frequencies > 0).sum() >= 2  # not the argmax every time
    assert (episode(Pose(1.0, 2.0, 0.5)) == drawn).all()  # the same start draws the same actions
    assert (episode(Pose(1.5, 2.0, 0.5)) != drawn).any()  # another start, other draws
    greedy = LearnedController(controller)
    assert {int(greedy.act(now, target, None)) for _ in range(20)} == {int(probabilities.argmax())}


def test_a_pair_network_rejects_a_wrong_number_of_views():
    module = PairModule(PairSpec("l", views=4, embedding=8, hidden=8, outputs=1, compare=True)).eval()
    with pytest.raises(ValueError, match=r"l: got 6 views per pair, expected 2 x 4"):
        module(torch.zeros(2, 6, 8))


def _alignment_by_loops(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`alignment_features` of one pair (K, D) worked out with plain loops over rotations and directions."""
    count = len(a)
    ua = a / np.linalg.norm(a, axis=1, keepdims=True)
    ub = b / np.linalg.norm(b, axis=1, keepdims=True)
    cosine = [[float(ua[k] @ ub[j]) for j in range(count)] for k in range(count)]
    profile = [sum(cosine[k][(k + s) % count] for k in range(count)) / count for s in range(count)]
    best = max(range(count), key=lambda s: profile[s])
    mean_a, mean_b = a.mean(0), b.mean(0)
    descriptors = float(mean_a @ mean_b / np.linalg.norm(mean_a) / np.linalg.norm(mean_b))
    return np.array(
        sorted(profile, reverse=True)
        + [cosine[k][(k + best) % count] for k in range(count)]
        + [descriptors]
        + sorted(max(row) for row in cosine)
        + sorted(max(cosine[k][j] for k in range(count)) for j in range(count))
    )


def test_alignment_features_match_the_cosines_worked_out_by_loops():
    from ptm.models.networks import alignment_features

    rng = np.random.default_rng(11)
    a, b = rng.normal(size=(2, 6, 5))
    got = alignment_features(torch.tensor(a)[None], torch.tensor(b)[None])[0].numpy()
    assert got.shape == (4 * 6 + 1,)
    assert np.allclose(got, _alignment_by_loops(a, b), atol=1e-12)


def test_alignment_features_find_a_turned_copy_of_a_panorama():
    from ptm.models.networks import alignment_features

    rng = np.random.default_rng(12)
    a = rng.normal(size=(8, 4))
    turned = np.roll(a, -3, axis=0)  # B's direction j is A's direction j + 3: the best rotation is 3
    features = alignment_features(torch.tensor(a)[None], torch.tensor(turned)[None])[0].numpy()
    profile, at_best = features[:8], features[8:16]
    assert profile[0] == pytest.approx(1.0) and (profile[1:] < 1.0 - 1e-6).all()  # one rotation matches exactly
    assert np.allclose(at_best, 1.0)  # every direction matched at that rotation
    assert features[16] == pytest.approx(1.0)  # the same mean embedding
    assert np.allclose(features[17:], 1.0)  # each direction found in the other panorama


def test_alignment_features_score_many_candidates_as_each_alone():
    from ptm.models.networks import alignment_features

    rng = np.random.default_rng(13)
    query, candidates = torch.tensor(rng.normal(size=(1, 4, 3))), torch.tensor(rng.normal(size=(5, 4, 3)))
    together = alignment_features(query, candidates)
    alone = torch.cat([alignment_features(query, candidate[None]) for candidate in candidates])
    assert torch.allclose(together, alone)


@pytest.mark.parametrize("compare", [False, True])
def test_l_scores_a_candidate_alike_whatever_candidates_are_scored_beside_it(compare):
    """A map built after asking L about other pairs first must score each pair as a map that did not: with
    float32 products a row's logit moved by about 1e-6 with the batch's size, enough to flip a threshold."""
    torch.manual_seed(3)
    module = PairModule(
        PairSpec("l", views=16, embedding=128, hidden=256, outputs=1, compare=compare)
    ).eval()  # tiny's L
    query, *candidates = _observations(301, bins=64, dim=128, seed=4)
    together = LearnedReachability(module).logits(query, candidates)
    for count in (1, 2, 5, 17, 64, 150):
        alone = LearnedReachability(module).logits(query, candidates[:count])
        assert np.abs(alone - together[:count]).max() < 1e-10, count


def test_l_s_panorama_comparison_reads_a_pair_alike_however_many_pairs_are_compared_at_once():
    """A trained L's logit moves by its weights times its features' error: on tiny's shapes (16 directions of
    128), float32 cosines moved by up to 4e-7 with the batch's size and with where the query's parts lay
    (a row kept from a batch, or computed alone), and one map's edge scores differed between Table 1 and
    the ablation."""
    views = np.random.default_rng(5).normal(size=(301, 16, 128)).astype(np.float16).astype(np.float32)
    parts = alignment_parts(views)  # every panorama's parts from one batch: the query's is a row of it
    together = alignment_rows(parts[0], parts[1:])
    alone_query = alignment_parts(views[:1])[0]
    for count in (1, 2, 3, 7, 50):
        alone = alignment_rows(alone_query, alignment_parts(views[1 : 1 + count]))
        assert np.abs(alone - together[:count]).max() < 1e-12, count


def test_another_tuple_of_the_same_views_reads_the_first_one_s_answers_and_other_views_get_a_pass():
    module = PairModule(PairSpec("sptm_retrieval", views=1, embedding=8, hidden=8, outputs=1, siamese=True)).eval()
    query, *others = _observations(7, bins=8, dim=8, seed=9)
    episode_memory = tuple(others)  # another episode of the group builds its own tuple of the same vertices
    copies = tuple(Observation(None, Pose(2.0, 0.0, 0.0), obs.embedding.copy()) for obs in others)
    changed = tuple(Observation(None, obs.true_pose, obs.embedding + np.float16(1)) for obs in others)
    reach, fresh = LearnedReachability(module), LearnedReachability(module)
    passes, outputs = [], reach.head._outputs
    reach.head._outputs = lambda rows: passes.append(len(rows)) or outputs(rows)
    for candidates in (tuple(others), episode_memory, copies):
        assert np.array_equal(reach.scores(query, candidates), fresh.scores(query, list(candidates)))
    assert passes == [6]
    assert np.array_equal(reach.scores(query, changed), fresh.scores(query, list(changed)))
    assert passes == [6, 6]
