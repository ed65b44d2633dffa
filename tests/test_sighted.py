"""C w/o delta p placing its target by the visual fix (ptm.models.sighted): which controller drives on which
hint, step by step, and how Table 5's methods build it."""

import math

import numpy as np
import pytest

from ptm.config import updated
from ptm.data.observations import Observation
from ptm.errors import InputError
from ptm.models.components import PoseHint
from ptm.models.sighted import FixPlacer, SightedController
from ptm.sim.geometry import Pose
from ptm.sim.motion import Action
from tests.conftest import RecordingController


class _Score:
    """L scoring every target `value`, keeping the candidates it was handed."""

    def __init__(self, value):
        self.value, self.asked = value, []

    def scores(self, query, candidates):
        self.asked.append(candidates)
        return np.full(len(candidates), self.value)


class _Fix:
    """A visual fix that places the target at `point` (None: not in sight), counting its calls."""

    def __init__(self, point):
        self.point, self.calls = point, 0

    def locate(self, current, target):
        self.calls += 1
        return self.point


def _sighted(score, point, gate=0.3):
    hinted, blind = RecordingController(Action.LEFT), RecordingController(Action.RIGHT)
    return SightedController(hinted, blind, FixPlacer(_Score(score), _Fix(point), gate)), hinted, blind


def _observation(x=0.0):
    return Observation(None, Pose(x, 0.0, 0.0))


def test_the_hinted_c_drives_on_the_fix_s_placement_while_l_is_above_the_gate_and_the_fix_sees():
    controller, hinted, blind = _sighted(0.5, Pose(1.0, 1.0, 0.0))
    assert controller.act(_observation(), _observation(1.0), None) == Action.LEFT
    assert blind.hints == [] and len(hinted.hints) == 1
    assert hinted.hints[0].bearing == pytest.approx(math.pi / 4) and hinted.hints[0].distance == pytest.approx(2**0.5)


@pytest.mark.parametrize(
    "score, point, asked_fix", [(0.5, None, 1), (0.3, Pose(1.0, 1.0, 0.0), 0), (0.1, Pose(1.0, 1.0, 0.0), 0)]
)
def test_c_without_delta_p_drives_with_no_hint_while_the_fix_sees_nothing_or_l_is_at_or_below_the_gate(
    score, point, asked_fix
):
    controller, hinted, blind = _sighted(score, point)
    assert controller.act(_observation(), _observation(1.0), None) == Action.RIGHT
    assert hinted.hints == [] and blind.hints == [None]
    assert controller.placer.fix.calls == asked_fix  # L at the gate (0.3) or below it: the fix is not asked


def test_nothing_carries_over_between_steps_and_l_is_asked_with_one_tuple_per_target():
    controller, hinted, blind = _sighted(0.5, Pose(2.0, 0.0, 0.0))
    first, second = _observation(1.0), _observation(2.0)
    for target in (first, first, second):
        controller.act(_observation(), target, None)
    controller.placer.fix.point = None
    controller.act(_observation(), second, None)
    assert [hint.distance for hint in hinted.hints] == [2.0, 2.0, 2.0] and blind.hints == [None]
    asked = controller.placer.reach.asked
    assert asked[0] == (first,) and asked[1] is asked[0] and asked[2] == (second,) and asked[3] is asked[2]


def test_the_sighted_controller_refuses_a_pose_hint():
    controller, _, _ = _sighted(0.5, Pose(1.0, 0.0, 0.0))
    with pytest.raises(InputError, match="takes no pose hint"):
        controller.act(_observation(), _observation(1.0), PoseHint(0.0, 1.0))


def test_a_method_with_the_visual_fix_and_the_hint_is_refused_naming_its_file_and_method(tmp_path):
    from ptm.experiments.spec import SpecError, load_experiment

    path = tmp_path / "fixed.yaml"
    path.write_text(
        "title: t\nevaluator: controller\npaper: none\nkey: distance_m\nheadline: success_pct\nmethods:\n"
        "  - {id: c, label: C, builder: c}\n  - {id: fixed, label: F, builder: c, visual_fix: true}\n"
    )  # hint left out: true
    with pytest.raises(SpecError, match=r"fixed\.yaml: methods\[1\].*visual_fix.*hint: false"):
        load_experiment(path)
    path.write_text(path.read_text().replace("visual_fix: true", "visual_fix: true, hint: false"))
    assert load_experiment(path).method("fixed").visual_fix


@pytest.mark.parametrize("visual_fix", [True, False])
def test_table5_s_fix_method_is_the_sighted_controller_on_the_learned_networks_and_plain_c_without_the_fix(
    micro_learned, micro_trained, visual_fix
):
    from ptm.experiments.context import HouseContext
    from ptm.experiments.controller import method_controller
    from ptm.experiments.spec import load_experiment
    from ptm.models.learned import LearnedController, LearnedReachability, LearnedTargetFix
    from ptm.sim.house import split_houses
    from tests.conftest import REPO

    method = load_experiment(REPO / "experiments" / "table5.yaml").method("c_no_hint_fix")
    params = updated(micro_learned, {"nav.fix.enabled": visual_fix})
    root = micro_trained["root"]
    context = HouseContext.open(params, root, split_houses(root, "test")[0], with_pixels=False)
    try:
        controller = method_controller(context, method)
        if not visual_fix:  # no fix to place the target: C w/o delta p itself
            assert isinstance(controller, LearnedController) and not controller.uses_hint
            return
        assert isinstance(controller, SightedController)
        assert controller.hinted.uses_hint and not controller.blind.uses_hint
        placer = controller.placer
        assert isinstance(placer.reach, LearnedReachability) and isinstance(placer.fix, LearnedTargetFix)
        assert placer.fix_threshold == params.nav.fix.gate_l
    finally:
        context.close()
