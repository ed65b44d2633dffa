"""L's Platt scaling: fitted as maximum likelihood on C's validation-house outcomes, and read by every navigator."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest
import torch

from ptm.experiments.context import HouseContext
from ptm.io import ArtifactError, read_json, write_json_atomic
from ptm.learn.modules import PairModule
from ptm.learn.store import embedding_tables, load_weights, model_dir, weights_path
from ptm.learn.train_reach import CALIBRATION_ROLLOUTS, calibrate_on_validation
from ptm.models.learned import view_indices
from ptm.models.platt import CALIBRATION_FILE, ScoreCalibration, fit_platt, read_calibration
from ptm.sim.house import split_houses


def sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def test_platt_scaling_recovers_the_logistic_that_drew_the_outcomes():
    rng = np.random.default_rng(3)
    logits = rng.normal(0.0, 3.0, 40000)
    reached = rng.random(40000) < sigmoid(0.5 * logits + 0.8)
    fitted = fit_platt(logits, reached)
    assert fitted.slope == pytest.approx(0.5, abs=0.03) and fitted.intercept == pytest.approx(0.8, abs=0.06)
    assert fitted(np.array([0.0, 2.0])) == pytest.approx(sigmoid(np.array([0.8, 1.8])), abs=0.02)


def test_platt_scaling_refuses_one_outcome_and_a_reversed_ranking():
    rng = np.random.default_rng(4)
    logits = rng.normal(0.0, 2.0, 2000)
    with pytest.raises(ValueError, match="both outcomes"):
        fit_platt(logits, np.ones(2000))
    with pytest.raises(ValueError, match="backwards"):
        fit_platt(logits, rng.random(2000) < sigmoid(-logits))


def test_a_missing_or_broken_calibration_file_names_itself_and_what_writes_it(tmp_path):
    with pytest.raises(ArtifactError, match=r"calibration\.json: missing .*ptm train l"):
        read_calibration(tmp_path / CALIBRATION_FILE)
    write_json_atomic(tmp_path / CALIBRATION_FILE, {"slope": -1.0, "intercept": 0.0})
    with pytest.raises(ArtifactError, match="slope: expected a positive"):
        read_calibration(tmp_path / CALIBRATION_FILE)
    write_json_atomic(tmp_path / CALIBRATION_FILE, {"slope": "steep"})
    with pytest.raises(ArtifactError, match="expected numbers slope and intercept"):
        read_calibration(tmp_path / CALIBRATION_FILE)


def _torch_logits(module: PairModule, frame: pd.DataFrame, tables: list) -> np.ndarray:
    """L's logits through its torch head on the cached embeddings (not the navigators' numpy path)."""
    logits = []
    with torch.no_grad():
        for row in frame.itertuples():
            table = tables[row.house]
            a, b = (
                table.row_at(node, front)[view_indices(module, len(table.row_at(node, front)))]
                for node, front in ((row.node_start, row.front_start), (row.node_target, row.front_target))
            )
            logits.append(float(module.head(torch.tensor(a).float()[None], torch.tensor(b).float()[None])[0, 0]))
    return np.array(logits)


def test_l_s_calibration_is_the_maximum_likelihood_fit_to_c_s_validation_outcomes(micro_learned, micro_trained):
    """At the maximum-likelihood fit of sigmoid(a x + b), the residuals y - p sum to zero and are orthogonal to
    the logits x (the two score equations), on the very rollouts it was fitted to: the validation house's."""
    root = micro_trained["root"]
    stored = read_json(model_dir(root, "l") / CALIBRATION_FILE)
    frame = pd.read_parquet(model_dir(root, "l") / CALIBRATION_ROLLOUTS)
    names = split_houses(root, "val")
    assert stored["houses"] == names and sorted(set(frame["house_name"])) == sorted(names)
    assert stored["pairs"] == len(frame) == micro_learned.training.l.calibration_pairs
    reached = frame["reached"].to_numpy().astype(float)
    assert 0 < reached.mean() < 1
    module = load_weights(weights_path(root, "l"), "l", PairModule)
    tables = embedding_tables(micro_learned, root, names)
    x = _torch_logits(module, frame, [tables[name] for name in names])
    residual = reached - sigmoid(stored["slope"] * x + stored["intercept"])
    assert abs(residual.mean()) < 2e-3 and abs((residual * x).mean()) < 2e-3 * max(1.0, np.abs(x).mean())
    assert stored["brier_calibrated"] <= stored["brier_raw"] + 1e-9


def test_navigation_reads_the_learned_l_through_its_calibration(micro_learned, micro_trained):
    root = micro_trained["root"]
    calibration = read_calibration(model_dir(root, "l") / CALIBRATION_FILE)
    assert calibration != ScoreCalibration()
    name = split_houses(root, "test")[0]
    context = HouseContext.open(micro_learned, root, name, with_pixels=False)
    try:
        observations = [step.observation for step in context.steps(0, 12)]
        scores = context.reach().scores(observations[0], observations[1:])
    finally:
        context.close()
    module = load_weights(weights_path(root, "l"), "l", PairModule)
    query = observations[0].embedding
    pick = view_indices(module, len(query))
    head = module.head.double()  # navigation's folded heads run in float64: so does the module they are held to
    candidates = np.stack([obs.embedding[pick] for obs in observations[1:]])
    with torch.no_grad():
        queries = torch.tensor(query[pick]).double()[None].expand(len(candidates), *query[pick].shape)
        logits = head(queries, torch.tensor(candidates).double())[:, 0].numpy()
    # compared as calibrated logits: the folded heads' weights were folded in float32, about 1e-7 off per logit
    # here (a float32 module was 6e-5 off on one CI run), and the slope scales what is left
    expected = calibration.slope * logits + calibration.intercept
    assert np.log(scores / (1 - scores)) == pytest.approx(expected, abs=1e-5 * max(1.0, abs(calibration.slope)))


def test_an_l_that_ranks_c_s_outcomes_backwards_is_read_raw_and_the_file_says_why(
    micro_learned, micro_trained, tmp_path
):
    root = tmp_path / "data"
    shutil.copytree(micro_trained["root"], root)
    module = load_weights(weights_path(root, "l"), "l", PairModule)
    assert read_calibration(model_dir(root, "l") / CALIBRATION_FILE).slope > 0  # the trained L ranks them forwards
    last = [layer for layer in module.head.modules() if isinstance(layer, torch.nn.Linear)][-1]
    with torch.no_grad():  # every logit negated: the same L ranking C's outcomes backwards
        last.weight.neg_()
        last.bias.neg_()
    assert calibrate_on_validation(micro_learned, root, module) == ScoreCalibration()
    stored = read_json(model_dir(root, "l") / CALIBRATION_FILE)
    assert "backwards" in stored["fallback"] and read_calibration(model_dir(root, "l") / CALIBRATION_FILE) == (
        ScoreCalibration()
    )
