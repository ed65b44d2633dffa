"""The report: bootstrap intervals within houses, claims decided from known inputs, and a report rebuilt
from a real MLflow store (rendered in headless Chromium where it is installed; CI installs it)."""

import base64
import math
import os
import re
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest

from ptm.cli import main
from ptm.experiments.intervals import cell_intervals, resample_means
from ptm.experiments.paper import Claim, load_paper
from ptm.experiments.result import units_frame
from ptm.report.stats import FAILS, HOLDS, UNMEASURED, decide
from tests.conftest import REPO, micro_cli


def _units(method, share, episodes=40, houses=("a", "b"), settings=(500.0,)):
    rng = np.random.default_rng(len(method))
    return units_frame(
        [
            {
                "method": method,
                "setting": setting,
                "house": house,
                "unit": f"{index}",
                "value": 100.0 * float(rng.random() < share),
            }
            for setting in settings
            for house in houses
            for index in range(episodes)
        ]
    )


def _claim(kind="better", **fields):
    return Claim(
        **{"id": "x", "text": "x", "experiment": "table1", "kind": kind, "first": "ptm", "second": "sptm", **fields}
    )


def test_bootstrap_resamples_within_houses():
    units = units_frame(
        [
            {"method": "m", "setting": 1.0, "house": house, "unit": str(index), "value": value}
            for house, value in (("a", 100.0), ("b", 0.0))
            for index in range(10)
        ]
    )
    means = resample_means(units, np.random.default_rng(0))
    assert np.allclose(means, 50.0)  # each house keeps its 10 units: no resample can tilt towards one house
    blocks = units_frame([{"method": "m", "setting": 1.0, "house": "a", "unit": "0", "value": 30.0, "n": 1000}])
    low, high = cell_intervals(blocks).loc[0, ["ci_low", "ci_high"]]
    half = 1.96 * math.sqrt(0.3 * 0.7 / 1000) * 100  # a block of 1000 binary outcomes at 30 %: 2.84 points
    assert (low, high) == pytest.approx((30 - half, 30 + half), abs=0.4)


def test_claims_are_decided_from_the_intervals():
    clear = pd.concat([_units("ptm", 0.9), _units("sptm", 0.2)])
    assert decide(_claim(), clear, higher_is_better=True).status == HOLDS
    assert decide(_claim(), clear, higher_is_better=False).status == FAILS  # the same numbers, lower is better
    reversed_ = pd.concat([_units("ptm", 0.1), _units("sptm", 0.8)])
    verdict = decide(_claim(), reversed_, higher_is_better=True)
    assert verdict.status == FAILS and "reversed at 500" in verdict.detail
    close = pd.concat([_units("ptm", 0.5, episodes=5), _units("sptm", 0.45, episodes=5)])
    assert decide(_claim(), close, higher_is_better=True).status == FAILS  # not shown: the interval includes 0
    assert decide(_claim(), None, True).status == UNMEASURED
    empty = decide(_claim(), clear.iloc[:0], True)
    assert empty.status == UNMEASURED and "has no units" in empty.detail
    assert decide(_claim(at=[1000.0]), clear, True).status == UNMEASURED  # a setting that was not run
    partly = decide(_claim(at=[500.0, 1000.0]), clear, True)  # one of the two named settings was not run
    assert partly.status == UNMEASURED and "1000" in partly.detail
    assert decide(_claim(second="nobody"), clear, True).status == UNMEASURED


def test_methods_run_on_the_same_episodes_are_compared_paired():
    spread = np.random.default_rng(3).uniform(20.0, 180.0, size=(2, 30))  # episodes far apart in difficulty

    def cell(method, offset, episodes=30):
        return units_frame(
            [
                {
                    "method": method,
                    "setting": 500.0,
                    "house": house,
                    "unit": f"{index % 3}/{index}",
                    "value": spread[number, index] + offset,
                }
                for number, house in enumerate(("a", "b"))
                for index in range(episodes)
            ]
        )

    same_episodes = pd.concat([cell("ptm", 5.0), cell("sptm", 0.0)])
    verdict = decide(_claim(), same_episodes, True)
    # ptm is 5 ahead on every episode, so every paired resample's difference is 5 exactly
    assert verdict.status == HOLDS and "500: +5.0 [+5.0, +5.0]" in verdict.detail
    # not the same units, so each method's spread (sd about 46 over 60 units) counts: one episode short, or
    # as many episodes with one of another id
    renamed = cell("sptm", 0.0).replace({"unit": {"0/0": "0/99"}})
    for other in (cell("sptm", 0.0, episodes=29), renamed):
        unpaired = decide(_claim(), pd.concat([cell("ptm", 5.0), other]), True)
        assert unpaired.status == FAILS and "interval includes 0" in unpaired.detail


def test_a_claim_needs_three_independent_houses_or_sequences_on_each_side():
    def units(method, share, sequences):  # 40 episodes per house, spread over `sequences` exploration sequences
        rng = np.random.default_rng(len(method))
        return units_frame(
            [
                {
                    "method": method,
                    "setting": 500.0,
                    "house": house,
                    "unit": f"{index % sequences}/{index}",
                    "value": 100.0 * float(rng.random() < share),
                }
                for house in ("a", "b")
                for index in range(40)
            ]
        )

    one_sequence = pd.concat([units("ptm", 0.9, 1), units("sptm", 0.2, 1)])  # 2 houses x 1 sequence: 2 units
    verdict = decide(_claim(), one_sequence, True)
    assert verdict.status == UNMEASURED and "rests on 2 independent units" in verdict.detail
    two_sequences = pd.concat([units("ptm", 0.9, 2), units("sptm", 0.2, 2)])  # 2 x 2 = 4
    assert decide(_claim(), two_sequences, True).status == HOLDS
    lopsided = pd.concat([units("ptm", 0.9, 2), units("sptm", 0.2, 1)])
    assert "sptm rests on 2" in decide(_claim(), lopsided, True).detail


def test_a_claim_on_fewer_units_than_its_experiment_needs_is_not_measured():
    clear = pd.concat([_units("ptm", 0.9, episodes=15), _units("sptm", 0.2, episodes=15)])  # 2 houses x 15: 30
    assert decide(_claim(), clear, True, min_units=30).status == HOLDS
    short = decide(_claim(), clear, True, min_units=31)
    assert short.status == UNMEASURED and "30 units at 500; the experiment needs 31" in short.detail
    lopsided = pd.concat([_units("ptm", 0.9, episodes=15), _units("sptm", 0.2, episodes=14)])  # sptm holds 28
    assert "28 units at 500" in decide(_claim(), lopsided, True, min_units=30).detail


def test_map_growth_claim_compares_growth_from_half_to_full_length():
    rows = []
    for house in ("a", "b"):
        for sequence in range(3):
            for length in (100.0, 200.0):
                rows.append(
                    {
                        "method": "ptm",
                        "setting": length,
                        "house": house,
                        "unit": str(sequence),
                        "value": 20.0 + sequence + (1.0 if length == 200 else 0.0),
                    }
                )
                rows.append(
                    {
                        "method": "sptm",
                        "setting": length,
                        "house": house,
                        "unit": str(sequence),
                        "value": length / 4 + sequence,
                    }
                )
    units = units_frame(rows)
    assert decide(_claim("slower_growth"), units, False).status == HOLDS
    swapped = units.assign(method=units["method"].map({"ptm": "sptm", "sptm": "ptm"}))
    assert decide(_claim("slower_growth"), swapped, False).status == FAILS
    assert decide(_claim("slower_growth", max_growth=1.5), units, False).status == HOLDS  # ptm grows about x1.05
    slower = units.assign(
        value=np.where((units["method"] == "ptm") & (units["setting"] == 200.0), units["value"] * 1.7, units["value"])
    )
    assert decide(_claim("slower_growth"), slower, False).status == HOLDS  # x1.8 is still slower than SPTM's x2 ...
    verdict = decide(_claim("slower_growth", max_growth=1.5), slower, False)
    assert verdict.status == FAILS and "converging: below x1.5" in verdict.detail  # ... but does not converge
    # growths of x1.5 +- 0.4 (PTM) and x1.6 +- 0.4 (SPTM) over six sequences: SPTM grows more on average, but the
    # interval of the difference includes 0, so the claim is not shown
    noisy = []
    for house in ("a", "b"):
        for sequence, spread in enumerate((-0.4, 0.0, 0.4)):
            for method, growth in (("ptm", 1.5 + spread), ("sptm", 1.6 - spread)):
                noisy += [
                    {"method": method, "setting": 100.0, "house": house, "unit": str(sequence), "value": 20.0},
                    {"method": method, "setting": 200.0, "house": house, "unit": str(sequence), "value": 20.0 * growth},
                ]
    assert decide(_claim("slower_growth"), units_frame(noisy), False).status == FAILS


def test_every_claim_of_the_paper_file_names_a_shipped_experiment_and_its_methods():
    from ptm.experiments.spec import experiment_names, load_experiment

    paper = load_paper(REPO / "reports" / "paper.yaml")
    names = experiment_names(REPO / "experiments")
    for claim in paper.claims:
        assert claim.experiment in names, claim.id
        ids = {method.id for method in load_experiment(REPO / "experiments" / f"{claim.experiment}.yaml").methods}
        assert {claim.first, claim.second} <= ids, claim.id
    for experiment, table in paper.experiments.items():
        ids = {method.id for method in load_experiment(REPO / "experiments" / f"{experiment}.yaml").methods}
        assert set(table.values) <= ids, experiment


@pytest.fixture(scope="module")
def report(micro_world, tmp_path_factory):
    """table5, table2 and figure5 on oracle components logged to a fresh sqlite MLflow store, then `ptm report`."""
    work = tmp_path_factory.mktemp("report")
    uri = f"sqlite:///{work / 'mlflow.db'}"
    common = [
        *micro_cli(micro_world["root"]),
        "--tracking-uri",
        uri,
        "--quiet",
    ]
    cwd = os.getcwd()
    os.chdir(work)
    try:
        for experiment in ("table5", "table2", "figure5"):
            assert main(["evaluate", experiment, *common, "--set", "components=oracle"]) == 0
        assert main(["report", *common, "--out", str(work / "reports")]) == 0
    finally:
        os.chdir(cwd)
    return {"dir": work / "reports", "uri": uri}


def test_report_is_rebuilt_from_mlflow_alone(report):
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=report["uri"])
    runs = client.search_runs([client.get_experiment_by_name("ptm").experiment_id])
    assert {run.data.tags["stage"] for run in runs} == {
        "evaluate@table5",
        "evaluate@table2",
        "evaluate@figure5",
        "report",
    }
    markdown = (report["dir"] / "report.md").read_text()
    report_run = next(run for run in runs if run.data.tags["stage"] == "report")
    assert {entry.path for entry in client.list_artifacts(report_run.info.run_id)} >= {"report.md", "report.html"}
    runs = [run for run in runs if run.data.tags["stage"].startswith("evaluate@")]
    for run in runs:
        assert run.info.run_id in markdown  # provenance: every evaluation run is cited
        assert run.data.tags["git_commit"]
    table5 = next(run for run in runs if run.data.tags["stage"] == "evaluate@table5")
    success = table5.data.metrics["table5.c.success_pct.distance_m_0.5"]
    ratio = f"{success / 97.9:.2f}"  # ours over the paper's 97.9, by hand
    assert re.search(rf"\| C \| 0.5 \| 97.9 \| {success:.1f} \| {ratio} \| [0-9.]+ to [0-9.]+ \| \d+ \|", markdown), (
        markdown
    )
    figure5 = next(run for run in runs if run.data.tags["stage"] == "evaluate@figure5")
    curve = client.get_metric_history(figure5.info.run_id, "figure5.sptm.vertices_mean")
    assert len(curve) >= 10 and sorted(point.step for point in curve)[-1] == 300  # one metric, step = length
    # micro has one test house and one exploration sequence: too few independent units for any claim
    assert re.search(
        r"the pose hint delta p helps C at 3 and 5 m \| table5 \| not measured \| c rests on 1 "
        r"independent units",
        markdown,
    )
    assert "fewer than 3 independent units" in markdown  # the rule is stated in words
    assert "PTM navigates more successfully than SPTM at every exploration length | table1 | not measured" in markdown
    assert "## Where we differ" in markdown and "| nav.step_budget | 300 |" in markdown
    assert "### The local controller C (section 4.1.1)" in markdown  # docs/choices.md closes it, section by section
    assert "**C compares its two panoramas before its trunk** (`ptm/models/networks.py`" in markdown
    page = (report["dir"] / "report.html").read_text()
    images = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert len(images) >= 2 and all(base64.b64decode(image)[:4] == b"\x89PNG" for image in images)
    assert 'src="http' not in page and "<link" not in page  # self-contained


def _chromium():
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.browser
@pytest.mark.skipif(
    _chromium() is None and not os.environ.get("CI"), reason="needs Debian's chromium (.ci/run installs it)"
)
def test_report_renders_in_headless_chromium(report, tmp_path):
    browser = _chromium()
    assert browser, "chromium is missing: .ci/run installs it with apt-get"
    page = report["dir"] / "report.html"
    flags = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=5000"]
    dom = subprocess.run([*flags, "--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120).stdout
    assert dom.count("<table") >= 4 and dom.count("<img") >= 2 and "Table 5: local controller" in dom
    shot = tmp_path / "report.png"
    subprocess.run(
        [*flags, f"--screenshot={shot}", "--window-size=1200,2400", page.as_uri()], capture_output=True, timeout=120
    )
    import cv2

    image = cv2.imread(str(shot))
    assert image is not None and image.shape[:2] == (2400, 1200)
    assert (image.reshape(-1, 3).std(axis=0) > 10).all()  # not a blank page: text, tables and figures drawn


def test_a_single_length_is_drawn_as_bars_and_several_as_lines(tmp_path):
    from mlflow.tracking import MlflowClient

    from ptm.report.build import curve_figure
    from ptm.report.collect import EvaluationRun, Record

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    client = MlflowClient(tracking_uri=uri)
    experiment = client.create_experiment("ptm")
    methods = [{"id": "ptm", "label": "Ours"}, {"id": "ptm_oracle_l", "label": "Ours, oracle L"}]
    runs = []
    for name, lengths in (("ablation", [2000]), ("table1", [500, 1000, 2000])):
        run_id = client.create_run(experiment).info.run_id
        for number, method in enumerate(methods):
            for length in lengths:
                client.log_metric(
                    run_id, f"{name}.{method['id']}.success_pct", 10.0 * number + length / 1000, step=length
                )
        runs.append(
            EvaluationRun(
                name,
                "learned C, L, R",
                run_id,
                {},
                {},
                {"name": name, "methods": methods},
                pd.DataFrame(),
                pd.DataFrame(),
            )
        )
    record = Record(uri, runs, [])
    bars = curve_figure(record, runs[:1], "success_pct", "success (%)", "ablation").axes[0]
    assert [patch.get_width() for patch in bars.patches] == [2.0, 12.0] and not bars.lines
    assert "2000 steps" in bars.get_title()
    lines = curve_figure(record, runs[1:], "success_pct", "success (%)", "table1").axes[0]
    assert len(lines.lines) == 2 and not lines.patches
    assert list(lines.lines[1].get_xdata()) == [500, 1000, 2000]


def test_a_choices_file_is_read_as_sections_of_bullets_with_their_continuation_lines(tmp_path):
    from ptm.report.differences import read_choices

    path = tmp_path / "choices.md"
    path.write_text(
        "# Title\n\nintro line\n\n## World\n\n- **Houses** are procedural,\n  with seeds.\n"
        "- Noise is Gaussian.\n\n## Memory\n\n- Shortcuts store D = 0.\n"
    )
    assert read_choices(path) == [
        ("World", ["**Houses** are procedural, with seeds.", "Noise is Gaussian."]),
        ("Memory", ["Shortcuts store D = 0."]),
    ]


def test_the_vision_probes_collisions_are_tabled_by_method_and_distance_in_percent():
    from ptm.report.build import collisions_table
    from ptm.report.collect import EvaluationRun

    spec = {"methods": [{"id": "c", "label": "C"}, {"id": "blind", "label": "blind"}, {"id": "gone", "label": "x"}]}
    table = pd.DataFrame(
        [
            {"method": method, "distance_m": distance, "collisions_per_step": share}
            for method, distance, share in (
                ("blind", 1.0, 0.5),
                ("c", 3.0, 0.125),
                ("c", 1.0, 0.0),
                ("blind", 3.0, 0.2),
            )
        ]
    )
    run = EvaluationRun("c_vision", "learned", "r", {}, {}, spec, table, pd.DataFrame())
    # by hand: 0.125 of the steps is 12.5 %; the methods in the spec's order, a method never run left out
    assert collisions_table(run).to_dict("records") == [
        {"method": "C", "1 m": "0.0", "3 m": "12.5"},
        {"method": "blind", "1 m": "50.0", "3 m": "20.0"},
    ]


def test_the_comparison_gives_ours_over_the_paper_and_marks_cells_below_the_experiment_s_minimum():
    from ptm.experiments.paper import Paper, PaperTable
    from ptm.report.build import comparison
    from ptm.report.collect import EvaluationRun

    spec = {
        "name": "table3",
        "key": "length",
        "headline": "relative_path_pct",
        "min_units": 3,
        "methods": [{"id": "sptm", "label": "SPTM"}, {"id": "ptm", "label": "Ours"}],
    }
    table = pd.DataFrame(
        [
            {"method": "sptm", "length": 500, "relative_path_pct": 100.0},
            {"method": "ptm", "length": 500, "relative_path_pct": 80.0},
            {"method": "sptm", "length": 1000, "relative_path_pct": 100.0},
            {"method": "ptm", "length": 1000, "relative_path_pct": 60.0},
        ]
    )
    per_episode = {(500, "sptm"): [100.0] * 3, (500, "ptm"): [70.0, 80.0, 90.0], (1000, "sptm"): [100.0] * 2}
    per_episode[(1000, "ptm")] = [50.0, 70.0]  # two episodes both completed at 1000 steps: under the minimum
    units = units_frame(
        [
            {"method": method, "setting": float(length), "house": "a", "unit": f"0/{index}", "value": value}
            for (length, method), values in per_episode.items()
            for index, value in enumerate(values)
        ]
    )
    values = {"sptm": {500.0: 100.0, 1000.0: 100.0}, "ptm": {500.0: 73.7, 1000.0: 84.6}}
    paper = Paper(experiments={"table3": PaperTable(source="Table 3", values=values)}, claims=[])
    run = EvaluationRun("table3", "learned", "r", {}, {}, spec, table, units)
    rows = {(row["method"], row["length"]): row for row in comparison([run], paper).to_dict("records")}
    assert rows[("Ours", "500")]["ours (learned)"] == "80.0"
    assert rows[("Ours", "500")]["ours / paper (learned)"] == "1.09"  # 80 / 73.7, by hand
    assert rows[("Ours", "500")]["n (learned)"] == "3"
    assert rows[("Ours", "1000")]["ours (learned)"] == "not measured (2 < 3)"
    assert rows[("Ours", "1000")]["ours / paper (learned)"] == "" and rows[("Ours", "1000")]["95% CI (learned)"] == ""


def test_table3_s_own_success_table_reads_each_method_s_row_in_the_spec_s_labels():
    from ptm.report.build import own_success_table
    from ptm.report.collect import EvaluationRun

    spec = {"methods": [{"id": "sptm", "label": "SPTM"}]}
    row = {"method": "sptm", "length": 500, "success_pct": 12.5, "own_successes": 10}
    table = pd.DataFrame([{**row, "path_over_shortest_pct": 131.25, "spl": 0.0953}, {**row, "method": "gone"}])
    run = EvaluationRun("table3", "learned", "r", {}, {}, spec, table, pd.DataFrame())
    assert own_success_table(run).to_dict("records") == [
        {
            "method": "SPTM",
            "length": "500",
            "success (%)": "12.5",
            "successes": "10",
            "path / shortest on its successes (%)": "131.2",
            "SPL": "0.095",
        }
    ]


def test_a_curve_figure_draws_the_paper_dashed_and_our_band_in_the_line_s_colour(tmp_path):
    from mlflow.tracking import MlflowClient

    from ptm.experiments.paper import Paper, PaperTable
    from ptm.report.build import curve_figure
    from ptm.report.collect import EvaluationRun, Record

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    client = MlflowClient(tracking_uri=uri)
    run_id = client.create_run(client.create_experiment("ptm")).info.run_id
    for length, value in ((500, 40.0), (1000, 60.0)):
        client.log_metric(run_id, "table1.sptm.success_pct", value, step=length)
    units = units_frame(  # four episodes a length in one house, all alike: the band is the mean itself
        [
            {"method": "sptm", "setting": float(length), "house": "a", "unit": f"0/{index}", "value": value}
            for length, value in ((500, 40.0), (1000, 60.0))
            for index in range(4)
        ]
    )
    spec = {"name": "table1", "headline": "success_pct", "methods": [{"id": "sptm", "label": "SPTM"}]}
    run = EvaluationRun("table1", "learned", run_id, {}, {}, spec, pd.DataFrame(), units)
    paper = Paper(
        experiments={"table1": PaperTable(source="t", values={"sptm": {500.0: 49.7, 2000.0: 69.2}})}, claims=[]
    )
    axes = curve_figure(Record(uri, [run], []), [run], "success_pct", "success (%)", "t", paper).axes[0]
    ours, theirs = axes.lines
    assert list(ours.get_ydata()) == [40.0, 60.0] and ours.get_linestyle() == "-"
    assert list(theirs.get_xdata()) == [500] and list(theirs.get_ydata()) == [49.7]  # the paper at our lengths only
    assert theirs.get_linestyle() == "--" and theirs.get_color() == ours.get_color()
    (band,) = axes.collections
    assert band.get_paths()[0].vertices[:, 1].min() == pytest.approx(40.0)
    assert band.get_paths()[0].vertices[:, 1].max() == pytest.approx(60.0)
    assert theirs.get_label() == "SPTM (paper)"
