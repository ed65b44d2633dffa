"""Oracle components are as limited as the networks they stand for; L is fitted to C's measured success."""

import json
import math

import numpy as np
import pytest

from ptm.data.observations import Observation
from ptm.experiments.context import HouseContext
from ptm.io import ArtifactError
from ptm.models.l_curve import fit_curve, load_curve, params_curve
from ptm.models.oracles import LCurve
from ptm.sim.geometry import Pose


def test_the_l_curve_by_hand():
    """p / (1 + exp((g - reach) / width)) x exp(-(g - e) / detour), with p 1, reach 3, width 0.5, detour 1."""
    curve = LCurve(1.0, 3.0, 0.5, 1.0)
    assert curve(3.0, 3.0) == pytest.approx(0.5)
    assert curve(4.0, 4.0) == pytest.approx(1 / (1 + math.e**2))  # 0.1192
    assert curve(3.5, 3.0) == pytest.approx(1 / (1 + math.e) * math.exp(-0.5))  # a 0.5 m detour: 0.1631
    assert curve.radius(0.5) == pytest.approx(3.0) and curve.radius(0.9) == pytest.approx(3.0 - 0.5 * math.log(9))
    assert LCurve(0.8, 3.0, 0.5, 1.0).radius(0.9) == 0.0  # never that sure


def test_fit_recovers_a_known_curve_from_binary_outcomes():
    truth = LCurve(1.0, 3.0, 0.4, 0.8)
    rng = np.random.default_rng(0)
    straight = rng.uniform(0.0, 6.0, 4000)
    geodesic = straight + rng.exponential(0.3, 4000) * (rng.random(4000) < 0.3)
    reached = rng.random(4000) < truth(geodesic, straight)
    fitted = fit_curve(geodesic, straight, reached, LCurve(1.0, 2.0, 1.0, 2.0))
    assert fitted.reach_m == pytest.approx(3.0, abs=0.1) and fitted.width_m == pytest.approx(0.4, abs=0.08)
    assert fitted.max_probability == 1.0  # held, not fitted
    assert truth.radius(0.5) == pytest.approx(3.0) and truth.radius(0.9) < truth.radius(0.5)


def test_calibration_follows_the_controllers_measured_success(micro, micro_world):
    stored = json.loads((micro_world["root"] / "calibration" / "oracle_l.json").read_text())
    assert stored["pairs"] == micro.oracle.calibration_pairs_per_house * micro.world.train_houses
    assert (stored["budget_steps"], stored["success_radius_m"]) == (30, 0.5)  # (paper) Table 5's protocol
    for key in ("success_with_hint", "success_without_hint"):  # a target within 0.5 m is reached before any step
        assert stored[key][0]["bin"] == "[0.0, 0.5)" and stored[key][0]["success"] == 1.0
    for key in ("success_with_hint", "success_without_hint"):
        for row in stored[key]:
            if row["pairs"] >= 15:  # the fit follows the measured rate where there is data
                assert abs(row["predicted"] - row["success"]) < 0.25, (key, row)
    hinted = {row["bin"]: row["success"] for row in stored["success_with_hint"]}
    blind = {row["bin"]: row["success"] for row in stored["success_without_hint"]}
    far = [bin_ for bin_ in hinted if bin_.startswith(("[2.0", "[2.5", "[3.0")) and bin_ in blind]
    assert (
        far and sum(hinted[bin_] for bin_ in far) > sum(blind[bin_] for bin_ in far) + 0.5
    )  # the hint helps beyond sight
    fitted = micro.model_copy(update={"oracle": micro.oracle.model_copy(update={"l_curve": "fitted"})})
    curve = load_curve(fitted, micro_world["root"])
    assert curve.reach_m == pytest.approx(stored["curve"]["reach_m"])
    assert load_curve(fitted, micro_world["root"], hint=False).reach_m < curve.reach_m
    assert load_curve(micro, micro_world["root"]) == params_curve(micro)  # micro evaluates on the params curve


def test_bad_calibration_files_are_named(micro, tmp_path):
    fitted = micro.model_copy(update={"oracle": micro.oracle.model_copy(update={"l_curve": "fitted"})})
    with pytest.raises(ArtifactError, match="run `ptm calibrate`"):
        load_curve(fitted, tmp_path)
    (tmp_path / "calibration").mkdir()
    (tmp_path / "calibration" / "oracle_l.json").write_text('{"curve": {"reach_m": 1.0}}')
    with pytest.raises(ArtifactError, match="oracle_l.json: curve: expected"):
        load_curve(fitted, tmp_path)


def test_rotation_is_exact_only_while_views_overlap(micro, micro_world):
    context = HouseContext.open(micro, micro_world["root"], micro_world["houses"][-1], with_pixels=False)
    try:
        rotation = context.oracle_rotation()
        nodes = context.truth.lattice.positions
        here = Pose(*nodes[0], 0.3)
        near = next(
            Pose(*node, -1.0)
            for node in nodes[1:]
            if 0.3 < math.dist(node, nodes[0]) < 1.0 and rotation.overlaps(nodes[:1], node[None, :])[0]
        )
        assert rotation.rotation(Observation(None, here), Observation(None, near)) == pytest.approx(-1.3)
        far_node = max(nodes, key=lambda node: math.dist(node, nodes[0]))
        batch = [
            (Observation(None, here), Observation(None, near)),
            (Observation(None, here), Observation(None, Pose(*far_node, -1.0))),
        ] * 2
        turns = rotation.rotations(batch)
        assert turns[0] == turns[2] == pytest.approx(-1.3) and turns[1] != turns[3]  # exact, guesses drawn anew
        far = max(nodes, key=lambda node: math.dist(node, nodes[0]))
        assert math.dist(far, nodes[0]) > micro.oracle.r_overlap_m
        answers = {
            round(rotation.rotation(Observation(None, here), Observation(None, Pose(*far, -1.0))), 6) for _ in range(5)
        }
        assert len(answers) == 5  # no overlap: a guess, not the truth
    finally:
        context.close()


@pytest.mark.parametrize("narrow", [False, True])
def test_the_oracle_l_reads_a_kept_candidate_tuple_only_for_that_very_tuple(micro, micro_world, narrow):
    """Asked about tuples in turn (a kept one, another, the first again), it scores as it does lists."""
    context = HouseContext.open(micro, micro_world["root"], micro_world["houses"][-1], with_pixels=False)
    try:
        reach, fresh = context.oracle_reach(narrow=narrow), context.oracle_reach(narrow=narrow)  # fresh: lists only
        nodes = context.truth.lattice.positions
        rng = np.random.default_rng(3)
        observations = [
            Observation(None, Pose(*nodes[index], float(rng.uniform(-math.pi, math.pi))))
            for index in rng.choice(len(nodes), 40, replace=False)
        ]
        first, second = tuple(observations[:20]), tuple(observations[20:])
        query = Observation(None, Pose(*nodes[0], 0.2))
        for candidates in (first, first, second, first):
            assert np.array_equal(reach.scores(query, candidates), fresh.scores(query, list(candidates)))
        assert not np.array_equal(fresh.scores(query, list(first)), fresh.scores(query, list(second)))
    finally:
        context.close()


def test_the_oracles_default_thresholds_keep_their_distances_when_the_curve_is_refit(micro, micro_world):
    """thresholds.oracle are radii: each curve turns them into its own L values, which fall at those radii."""
    radii = micro.thresholds.oracle
    kept = {}
    for curve in (LCurve(1.0, 3.3, 0.43, 1.3), LCurve(1.0, 3.6, 0.41, 0.87)):
        context = HouseContext.open(
            micro, micro_world["root"], micro_world["houses"][-1], with_pixels=False, curves=(curve, curve)
        )
        try:
            theta = context.thresholds
        finally:
            context.close()
        for name in ("shortcut", "sparsify", "reach"):
            assert curve.radius(getattr(theta, name)) == pytest.approx(getattr(radii, f"{name}_m"), abs=1e-6)
        assert theta.shortcut > theta.reach > theta.sparsify  # nearer means likelier
        kept[curve] = theta
    first, second = kept.values()
    assert first.shortcut != pytest.approx(second.shortcut, abs=1e-6)  # one radius, two L values


def test_an_oracle_radius_where_the_curve_is_still_1_is_a_clear_error(micro, micro_world):
    steep = LCurve(1.0, 3.0, 0.01, 1.0)  # L rounds to exactly 1 well inside 3 m
    near = micro.model_copy(
        update={
            "thresholds": micro.thresholds.model_copy(
                update={"oracle": micro.thresholds.oracle.model_copy(update={"shortcut_m": 0.2})}
            )
        }
    )
    context = HouseContext.open(
        near, micro_world["root"], micro_world["houses"][-1], with_pixels=False, curves=(steep, steep)
    )
    try:
        with pytest.raises(ValueError, match=r"thresholds.oracle.shortcut_m: .* is 1 at 0.2 m"):
            _ = context.thresholds
    finally:
        context.close()
