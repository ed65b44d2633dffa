"""Learned L and R between exploration steps, kept on disk for every later build (ptm.experiments.pair_cache)."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ptm.config import load_params
from ptm.experiments.context import PairTables
from ptm.experiments.pair_cache import CACHE_DIR, fill_from, keep
from ptm.experiments.paper import load_paper
from ptm.experiments.registry import evaluate
from ptm.experiments.spec import load_experiment
from ptm.io import read_npz, write_npz_atomic
from ptm.sim.house import split_houses

REPO = Path(__file__).resolve().parents[1]


def test_kept_entries_merge_with_another_process_and_fill_only_what_is_unknown(tmp_path):
    path = tmp_path / "pairs.npz"
    first = PairTables.empty(4)
    first.scores[1, 0], first.turns[1, 0] = 0.25, -1.5
    keep(path, first.scores, first.turns)
    second = PairTables.empty(4)
    second.scores[3, 2] = 0.75
    second.scores[1, 0] = 0.5  # asked by this process already: what the file holds does not replace it
    keep(path, second.scores, second.turns)  # written since `first` was kept: the file gains the union
    assert second.turns[1, 0] == -1.5
    fresh = PairTables.empty(4)
    fill_from(path, fresh.scores, fresh.turns)
    assert fresh.scores[1, 0] == 0.5 and fresh.scores[3, 2] == 0.75 and fresh.turns[1, 0] == -1.5
    assert np.isnan(fresh.scores).sum() == 14 and np.isnan(fresh.turns).sum() == 15
    assert fresh.known == 3


def test_a_damaged_or_foreign_file_is_asked_again_and_rewritten(tmp_path, caplog):
    path = tmp_path / "pairs.npz"
    path.write_bytes(b"not an archive")
    tables = PairTables.empty(3)
    with caplog.at_level(logging.WARNING, logger="ptm.experiments.pair_cache"):
        fill_from(path, tables.scores, tables.turns)
    assert tables.known == 0 and str(path) in caplog.text and "asked again" in caplog.text
    tables.scores[2, 0] = 0.5
    keep(path, tables.scores, tables.turns)
    assert read_npz(path)["score_values"].tolist() == [0.5]
    caplog.clear()
    other = PairTables.empty(5)  # kept for 3 steps: not this list's matrices
    with caplog.at_level(logging.WARNING, logger="ptm.experiments.pair_cache"):
        fill_from(path, other.scores, other.turns)
    assert other.known == 0 and "kept for 3 steps, not 5" in caplog.text


def _linked_data(root: Path, into: Path) -> Path:
    """A data folder that links every artifact of `root` but keeps a cache of its own."""
    into.mkdir()
    for child in root.iterdir():
        if child.name != "cache":
            (into / child.name).symlink_to(child)
    return into


def _table2(params, root: Path) -> pd.DataFrame:
    spec = load_experiment(REPO / "experiments" / "table2.yaml")
    return evaluate(spec, params, root, load_paper(REPO / "reports" / "paper.yaml")).table


def test_a_later_run_reads_the_kept_pairs_and_builds_the_same_maps(micro_trained, tmp_path):
    root = _linked_data(micro_trained["root"], tmp_path / "data")
    uncached = _table2(load_params(REPO / "params.yaml", "micro", ["parallel.reuse=false"]), root)
    assert not (root / CACHE_DIR).exists()
    params = load_params(REPO / "params.yaml", "micro")
    first = _table2(params, root)
    kept = sorted((root / CACHE_DIR).glob("*.npz"))
    assert len(kept) == params.explore.sequences_per_house * len(split_houses(root, "test"))  # one per sequence
    stamps = [path.stat().st_mtime_ns for path in kept]
    again = _table2(params, root)
    assert [path.stat().st_mtime_ns for path in kept] == stamps  # every pair was kept: nothing new to write
    pd.testing.assert_frame_equal(first, uncached)
    pd.testing.assert_frame_equal(again, uncached)
    for path in kept:  # every kept L says "reachable": every close pair of PTM's maps is then joined by a shortcut
        arrays = read_npz(path)
        write_npz_atomic(path, {**arrays, "score_values": np.ones_like(arrays["score_values"])})
    poisoned = _table2(params, root).set_index(["method", "r_m"])
    clean = uncached.set_index(["method", "r_m"])
    ptm_rows = [index for index in clean.index if index[0].startswith("ptm")]
    assert (clean.loc[ptm_rows, "connected_pct"] < 100).any()
    assert (poisoned.loc[ptm_rows, "connected_pct"] == 100).all()
    assert poisoned.loc["sptm", "connected_pct"].tolist() == clean.loc["sptm", "connected_pct"].tolist()


def test_oracle_components_keep_no_pairs(micro, micro_world, tmp_path):
    root = _linked_data(micro_world["root"], tmp_path / "data")
    _table2(micro, root)
    assert not (root / CACHE_DIR).exists()


@pytest.mark.parametrize("change", ["weights", "steps"])
def test_the_key_names_the_networks_and_the_steps(micro_learned, micro_trained, change):
    from ptm.experiments.context import HouseContext
    from ptm.experiments.pair_cache import tables_key

    context = HouseContext.open(micro_learned, micro_trained["root"], split_houses(micro_trained["root"], "test")[0])
    try:
        steps = context.steps(0)
        reach, rotation = context.reach(), context.rotation()
        key = tables_key(reach, rotation, steps)
        assert key is not None and tables_key(context.reach(), context.rotation(), steps) == key
        if change == "weights":
            weight, bias = rotation.scorer.layers[-1]
            rotation.scorer.layers[-1] = (weight, bias + 1e-12)
            assert tables_key(reach, rotation, steps) != key
        else:
            assert tables_key(reach, rotation, steps[:-1]) != key
            assert tables_key(reach, rotation, steps[1:] + steps[:1]) != key
        assert tables_key(context.oracle_reach(), rotation, steps) is None
    finally:
        context.close()


def _navigation(params, root: Path, name: str, methods: list[str]) -> pd.DataFrame:
    spec = load_experiment(REPO / "experiments" / f"{name}.yaml")
    spec = spec.model_copy(update={"methods": [spec.method(method) for method in methods]})
    return evaluate(spec, params, root, load_paper(REPO / "reports" / "paper.yaml")).table


def test_table3_reads_the_episodes_table1_ran_and_gives_the_same_rows(micro_trained, tmp_path):
    from ptm.experiments.episode_cache import CACHE_DIR as EPISODES

    root = _linked_data(micro_trained["root"], tmp_path / "data")
    off = load_params(REPO / "params.yaml", "micro", ["parallel.reuse=false"])
    first = ["sptm", "ptm_sparsify_09"]
    table1_alone = _navigation(off, root, "table1", first)
    table3_alone = _navigation(off, root, "table3", ["sptm", "ptm_shortcut_09"])
    assert not (root / EPISODES).exists()
    params = load_params(REPO / "params.yaml", "micro")
    pd.testing.assert_frame_equal(_navigation(params, root, "table1", first), table1_alone)
    groups = len(params.explore.lengths) * params.explore.sequences_per_house * len(split_houses(root, "test"))
    kept = {path: path.stat().st_mtime_ns for path in (root / EPISODES).glob("*.json")}
    assert len(kept) == 2 * groups  # one file per method, length, house and sequence
    table3 = _navigation(params, root, "table3", ["sptm", "ptm_shortcut_09"])
    pd.testing.assert_frame_equal(table3, table3_alone)
    now = {path: path.stat().st_mtime_ns for path in (root / EPISODES).glob("*.json")}
    assert len(now) == 3 * groups and all(now[path] == stamp for path, stamp in kept.items())  # SPTM's were read
    for path in now:  # every kept episode now says it succeeded
        group = json.loads(path.read_text())
        path.write_text(json.dumps({**group, "rows": [{**row, "success": True} for row in group["rows"]]}))
    poisoned = _navigation(params, root, "table3", ["sptm", "ptm_shortcut_09"])
    assert (table3_alone["success_pct"] < 100).any() and (poisoned["success_pct"] == 100).all()


def test_the_episodes_key_reads_the_data_s_contents_and_the_method(micro_learned, micro_trained, tmp_path):
    import shutil

    from ptm.experiments.episode_cache import group_key

    method = load_experiment(REPO / "experiments" / "table1.yaml").method("sptm")
    same = _linked_data(micro_trained["root"], tmp_path / "same")
    changed = _linked_data(micro_trained["root"], tmp_path / "changed")
    for root in (same, changed):  # a copy of its own of L's calibration folder, the same bytes
        (root / "calibration").unlink()
        shutil.copytree(micro_trained["root"] / "calibration", root / "calibration")
    first = next(path for path in sorted((changed / "calibration").rglob("*")) if path.is_file())
    first.write_bytes(first.read_bytes() + b" ")
    key = group_key(micro_learned, micro_trained["root"], "test_000", 0, method, 300)
    assert key is not None and group_key(micro_learned, same, "test_000", 0, method, 300) == key
    assert group_key(micro_learned, changed, "test_000", 0, method, 300) != key
    assert group_key(micro_learned, same, "test_000", 0, method, 200) != key
    assert group_key(micro_learned, same, "test_000", 1, method, 300) != key
    other = method.model_copy(update={"keep_fraction": 0.5})
    assert group_key(micro_learned, same, "test_000", 0, other, 300) != key
    relabelled = method.model_copy(update={"id": "baseline", "label": "Baseline"})
    assert group_key(micro_learned, same, "test_000", 0, relabelled, 300) == key  # the same episodes, named apart
    handed = method.model_copy(update={"oracles": ["c"]})
    assert group_key(micro_learned, same, "test_000", 0, handed, 300) is None
    kept = next(path for path in sorted((same / "calibration").rglob("*")) if path.is_file())
    kept.write_bytes(kept.read_bytes() + b" ")  # rewritten while this process runs, as a retraining would
    assert group_key(micro_learned, same, "test_000", 0, method, 300) == group_key(
        micro_learned, changed, "test_000", 0, method, 300
    )
