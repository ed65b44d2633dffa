"""`ptm report`: the paper's tables, figures and claims rebuilt from MLflow, with the paper's numbers beside ours.

Everything comes from the tracking store (`collect`): tables, units and figures are run artifacts,
curves are metric histories. Only the paper's own numbers and claims come from `reports/paper.yaml`.
"""

from __future__ import annotations

import io
import math
import textwrap
from pathlib import Path
from typing import Any

import pandas as pd

from ptm.experiments.intervals import cell_intervals
from ptm.experiments.paper import Paper
from ptm.experiments.result import setting_label
from ptm.report.collect import EvaluationRun, Record, collect, metric_curve
from ptm.report.differences import CHOICES, SCALE, description, evaluator_reading, read_choices
from ptm.report.document import Block, Heading, Image, Paragraph, Table, write_html, write_markdown
from ptm.report.stats import CLAIM_RULE, decide
from ptm.tracking.models import ModelVersion

ORDER = (
    "table1",
    "table2",
    "table3",
    "table4",
    "table5",
    "c_vision",
    "figure4",
    "figure5",
    "mesh_navigation",
    "ablation",
    "table1_swept",
    "table1_sptm_swept",
)
TITLE = "Factoring Metrics into Panoramic Topological Memory for Navigation: reproduction report"


def _png(figure) -> bytes:
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    plt.close(figure)
    return buffer.getvalue()


def _number(value: float | None, digits: int = 1) -> str:
    return "" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def method_labels(spec: dict) -> dict[str, str]:
    """An experiment spec's method labels by method id, in the spec's order."""
    return {method["id"]: method["label"] for method in spec["methods"]}


def ratio(ours: float | None, theirs: float | None) -> str:
    """Ours over the paper's number, to two places ('' where either is missing or the paper's is 0)."""
    if ours is None or theirs is None or math.isnan(ours) or theirs == 0:
        return ""
    return f"{ours / theirs:.2f}"


def comparison(runs: list[EvaluationRun], paper: Paper) -> pd.DataFrame:
    """Method x setting: the paper's number, then for each run (components) ours, ours over the paper's, its 95%
    CI and n; a cell with fewer units than the experiment's `min_units` reads not measured."""
    spec = runs[0].spec
    labels = method_labels(spec)
    key, fewest = spec["key"], int(spec.get("min_units", 0))
    cells = {run.components: cell_intervals(run.units).set_index(["method", "setting"]) for run in runs}
    rows = []
    for method in labels:
        settings = sorted(
            {float(setting) for run in runs for setting in run.table.loc[run.table["method"] == method, key]}
        )
        for setting in settings:
            theirs = paper.value(spec["name"], method, setting)
            row = {"method": labels[method], key: setting_label(setting), "paper": _number(theirs)}
            for run in runs:
                table = run.table[(run.table["method"] == method) & (run.table[key].astype(float) == setting)]
                ours = float(table[spec["headline"]].iloc[0]) if len(table) else None
                cell = (
                    cells[run.components].loc[(method, setting)]
                    if (method, setting) in cells[run.components].index
                    else None
                )
                count = 0 if cell is None else int(cell["n"])
                if count < fewest:
                    ours, cell = None, None
                    row[f"ours ({run.components})"] = f"not measured ({count} < {fewest})"
                else:
                    row[f"ours ({run.components})"] = _number(ours)
                row[f"ours / paper ({run.components})"] = ratio(ours, theirs)
                row[f"95% CI ({run.components})"] = (
                    ""
                    if cell is None or math.isnan(cell["ci_low"])
                    else f"{cell['ci_low']:.1f} to {cell['ci_high']:.1f}"
                )
                row[f"n ({run.components})"] = str(count)
            rows.append(row)
    return pd.DataFrame(rows)


def own_success_table(run: EvaluationRun) -> pd.DataFrame:
    """Method x length: each method's paths over its own successes against the shortest path, and its SPL."""
    labels = method_labels(run.spec)
    return pd.DataFrame(
        [
            {
                "method": labels[row["method"]],
                "length": setting_label(float(row["length"])),
                "success (%)": _number(float(row["success_pct"])),
                "successes": str(int(row["own_successes"])),
                "path / shortest on its successes (%)": _number(float(row["path_over_shortest_pct"])),
                "SPL": _number(float(row["spl"]), 3),
            }
            for _, row in run.table.iterrows()
            if row["method"] in labels
        ]
    )


def claims_table(record: Record, paper: Paper) -> pd.DataFrame:
    """Each claim of the paper, decided per components from our intervals."""
    components = sorted({run.components for run in record.evaluations})
    rows = []
    for claim in paper.claims:
        row = {"claim": claim.text, "table": claim.experiment}
        for label in components:
            run = next((run for run in record.runs_of(claim.experiment) if run.components == label), None)
            verdict = (
                decide(claim, run.units, run.spec.get("higher_is_better", True), min_units=run.spec.get("min_units", 0))
                if run
                else decide(claim, None, True)
            )
            row[label] = verdict.status
            row[f"evidence ({label})"] = verdict.detail
        rows.append(row)
    return pd.DataFrame(rows)


def curve_figure(
    record: Record, runs: list[EvaluationRun], metric: str, ylabel: str, title: str, paper: Paper | None = None
):
    """One line per method and components from the runs' metric histories (step = exploration length), with
    its 95% band where the metric is the experiment's headline and the paper's values dashed in its colour;
    one bar each where every history holds a single length (nothing to draw a line through)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = [
        (run, method, method["label"] if len(runs) == 1 else f"{method['label']} ({run.components})", curve)
        for run in runs
        for method in run.spec["methods"]
        if (curve := metric_curve(record.uri, run.run_id, f"{run.spec['name']}.{method['id']}.{metric}"))
    ]
    curves = [(label, curve) for _, _, label, curve in lines]
    if curves and all(len(curve) == 1 for _, curve in curves):
        figure, axes = plt.subplots(figsize=(8, 1.2 + 0.35 * len(curves)), dpi=110)
        values = [curve[0][1] for _, curve in curves]
        axes.barh(range(len(curves)), values)
        axes.set_yticks(range(len(curves)), [label for label, _ in curves], fontsize=7)
        axes.invert_yaxis()
        for row, value in enumerate(values):
            axes.text(value, row, f" {value:.1f}", va="center", fontsize=7)
        lengths = sorted({curve[0][0] for _, curve in curves})
        axes.set_xlabel(ylabel)
        axes.set_title(textwrap.fill(f"{title} ({', '.join(map(str, lengths))} steps)", 90), fontsize=9)
        figure.tight_layout()
        return figure
    figure, axes = plt.subplots(figsize=(8, 4), dpi=110)
    bands = {
        run.run_id: cell_intervals(run.units) for run in runs if metric == run.spec.get("headline") and len(run.units)
    }
    drawn_paper: set[str] = set()
    for run, method, label, curve in lines:
        steps, measured = zip(*curve)
        (line,) = axes.plot(steps, measured, marker="o", markersize=3, label=label)
        if run.run_id in bands:
            cells = bands[run.run_id]
            cell = cells[cells["method"] == method["id"]].sort_values("setting")
            axes.fill_between(cell["setting"], cell["ci_low"], cell["ci_high"], color=line.get_color(), alpha=0.15)
        printed = {} if paper is None else {step: paper.value(run.spec["name"], method["id"], step) for step in steps}
        theirs = [(step, number) for step, number in printed.items() if number is not None]
        if theirs and method["id"] not in drawn_paper:
            drawn_paper.add(method["id"])
            axes.plot(*zip(*theirs), linestyle="--", color=line.get_color(), label=f"{method['label']} (paper)")
    axes.set_xlabel("exploration length (steps)")
    axes.set_ylabel(ylabel)
    axes.set_title(title)
    axes.legend(fontsize=7)
    figure.tight_layout()
    return figure


def collisions_table(run: EvaluationRun) -> pd.DataFrame:
    """Method x goal distance: the share of a vision probe's steps that met an obstacle, in percent."""
    labels = method_labels(run.spec)
    table = run.table.assign(collided_pct=100.0 * run.table["collisions_per_step"].astype(float))
    wide = table.pivot(index="method", columns="distance_m", values="collided_pct")
    return pd.DataFrame(
        [
            {"method": labels[method], **{f"{distance:g} m": _number(wide.loc[method, distance]) for distance in wide}}
            for method in labels
            if method in wide.index
        ]
    )


def training_figure(record: Record):
    """Each network's training loss against its step, from MLflow."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = [run for run in record.training if run.curve]
    columns = min(4, len(curves))
    rows = math.ceil(len(curves) / columns)
    figure, axes = plt.subplots(rows, columns, figsize=(3.2 * columns, 2.6 * rows), dpi=110, squeeze=False)
    for axis, run in zip(axes.flat, curves):
        steps, values = zip(*run.curve)
        axis.plot(steps, values, linewidth=1)
        axis.set_title(f"{run.network} ({run.metric})", fontsize=8)
        axis.set_xlabel("step", fontsize=7)
        axis.tick_params(labelsize=7)
    for axis in list(axes.flat)[len(curves) :]:
        axis.axis("off")
    figure.tight_layout()
    return figure


def model_link(uri: str, version: ModelVersion) -> str:
    """A registered version as Markdown: a link into the tracking server's UI, or its `models:/` URI."""
    if uri.startswith(("http://", "https://")):
        return (
            f"[{version.name} v{version.version}]({uri.rstrip('/')}/#/models/{version.name}/versions/{version.version})"
        )
    return f"`{version.uri}`"


def models_line(uri: str, run: EvaluationRun) -> str:
    """Which registered model versions a run's table came from."""
    return (
        f"Models ({run.components}): " + ", ".join(model_link(uri, run.models[key]) for key in sorted(run.models)) + "."
    )


def _detail_tables(runs: list[EvaluationRun], spec: dict[str, Any]) -> list[Block]:
    """The tables beside an experiment's comparison: Table 3's own successes, the vision probes' collisions."""
    blocks: list[Block] = []
    if spec.get("summary") == "relative_path":
        for run in runs:
            if "own_successes" in run.table:
                blocks += [
                    Paragraph(
                        f"Each method on its own episodes ({run.components}): its successes, the mean over them of "
                        "its path against the shortest path, and SPL over every episode; this reads where few "
                        "episodes succeed for every method."
                    ),
                    Table(own_success_table(run)),
                ]
    if spec["evaluator"] == "vision":
        for run in runs:
            if "collisions_per_step" in run.table:
                blocks += [
                    Paragraph(f"Steps that met an obstacle, in percent of each probe's steps ({run.components}):"),
                    Table(collisions_table(run)),
                ]
    return blocks


def _curve_images(record: Record, runs: list[EvaluationRun], name: str, paper: Paper) -> list[Block]:
    """An experiment's curves from MLflow's metric histories: Figure 5's two, or success by length."""
    spec = runs[0].spec
    blocks: list[Block] = []
    if spec["evaluator"] == "map_size":
        for metric, ylabel in (
            ("vertices_mean", "vertices in memory"),
            ("coverage_pct", "coverage of explored space (%)"),
        ):
            blocks.append(
                Image(
                    f"{name}-{metric}.png",
                    _png(curve_figure(record, runs, metric, ylabel, spec["title"], paper)),
                    f"{spec['title']}: {ylabel} (MLflow metric history)",
                )
            )
    elif spec["key"] == "length" and spec["evaluator"] == "navigation" and spec.get("summary") == "success":
        against = "by method" if spec.get("lengths") == "longest" else "against exploration length"
        blocks.append(
            Image(
                f"{name}-success.png",
                _png(curve_figure(record, runs, "success_pct", "success (%)", spec["title"], paper)),
                f"{spec['title']}: success {against} (MLflow metric history)",
            )
        )
    return blocks


def _experiment_blocks(record: Record, name: str, paper: Paper) -> list[Block]:
    runs = record.runs_of(name)
    spec = runs[0].spec
    source = paper.experiments[name].source if name in paper.experiments else f"{spec['paper']} (no numbers to compare)"
    blocks: list[Block] = [
        Heading(2, spec["title"]),
        Paragraph(
            f"Paper: {source}. Ours: {spec['headline']} by {spec['key']}, from MLflow runs "
            + ", ".join(f"{run.run_id} ({run.components})" for run in runs)
            + "."
        ),
        Paragraph(evaluator_reading(spec["evaluator"])),
        *[Paragraph(models_line(record.uri, run)) for run in runs if run.models],
    ]
    if spec["evaluator"] != "maps":
        blocks.append(Table(comparison(runs, paper)))
    blocks += _detail_tables(runs, spec) + _curve_images(record, runs, name, paper)
    for run in runs:
        for figure_name, png in sorted(run.figures.items()):
            if spec["evaluator"] != "map_size":
                blocks.append(
                    Image(f"{run.components.split()[0]}-{figure_name}", png, f"{figure_name} ({run.components})")
                )
    return blocks


SPTM_THRESHOLDS = {"reach": "nav.sptm.waypoint_threshold", "local": "nav.sptm.local_threshold"}  # its s_reach, s_local


def params_threshold(params: dict[str, str], kind: str, name: str, builder: str = "ptm") -> str:
    """A threshold as the evaluations' params set it: `thresholds.<kind>.<name>`, the oracle's radius, or for
    the visual fix's gate `nav.fix.gate_l` (the learned L) or the oracle L at `nav.fix.gate_m`; SPTM's
    s_reach and s_local are its published values in `nav`."""
    if builder == "sptm":
        return f"{params.get(SPTM_THRESHOLDS[name], '?')} (SPTM's published)"
    if name == "fix":
        return params.get("nav.fix.gate_l", "?") if kind == "learned" else f"L at {params.get('nav.fix.gate_m')} m"
    return params.get(f"thresholds.{kind}.{name}", f"L at {params.get(f'thresholds.{kind}.{name}_m', '?')} m")


def _sweep_blocks(record: Record) -> list[Block]:
    """Each sweep: its best thresholds beside the params' (the paper's where it gives them), its trials, figures."""
    if not record.sweeps:
        return []
    first = record.evaluations[0]
    kind = first.params.get("components", "learned")
    blocks: list[Block] = [Heading(2, "Threshold sweeps (validation houses)")]
    for sweep in record.sweeps:
        spec = sweep.spec
        builder = next(
            (
                method.get("builder", "ptm")
                for run in record.runs_of(str(spec.get("experiment")))
                for method in run.spec["methods"]
                if method["id"] == spec.get("method")
            ),
            "ptm",
        )
        rows = [
            {
                "threshold": f"s_{name}" if builder == "sptm" else f"theta_{name}",
                "best (validation houses)": f"{value:.4f}",
                "params / paper": params_threshold(first.params, kind, name, builder),
            }
            for name, value in sorted(sweep.best.get("thresholds", {}).items())
        ]
        values = ", ".join(
            f"{metric} {value:.1f}"
            for metric, value in zip(
                [objective["metric"] for objective in spec.get("objectives", [])], sweep.best.get("values", [])
            )
        )
        states = sweep.trials["state"].value_counts().to_dict() if "state" in sweep.trials else {}
        blocks += [
            Heading(3, f"{sweep.name}: {spec.get('experiment')} / {spec.get('method')}"),
            Paragraph(
                f"MLflow run {sweep.run_id}; {len(sweep.trials)} trials ({states}); best trial "
                f"{sweep.best.get('trial')}: {values}. Test-house results with these thresholds, if "
                "an experiment takes them (`thresholds_from`), are under that experiment above."
            ),
            Table(pd.DataFrame(rows)),
        ]
        blocks += [
            Image(f"{sweep.name}-{name}", png, f"{sweep.name}: {name} (Optuna)")
            for name, png in sorted(sweep.figures.items())
        ]
    return blocks


def _differences(record: Record, choices: Path | None) -> list[Block]:
    first = record.evaluations[0]
    rows = [{"parameter": key, "value": first.params.get(key, ""), "what it is": description(key)} for key in CHOICES]
    kinds = sorted({run.components for run in record.evaluations})
    blocks: list[Block] = [
        Heading(2, "Where we differ"),
        Paragraph(SCALE),
        Paragraph(
            f"Noise: {description('motion.actuation_sigma_xy_m')}; odometry likewise "
            f"({first.params.get('motion.odometry_sigma_xy_m', '')} m, "
            f"{first.params.get('motion.odometry_sigma_theta_deg', '')} degrees)."
        ),
        Paragraph(
            "Components in this report: " + "; ".join(kinds) + ". Oracle rows are upper bounds: each "
            "oracle is as limited as the network it stands for (ptm/models/oracles.py)."
        ),
        Table(pd.DataFrame(rows)),
        Paragraph("How each table reads the paper where it is silent: under each table above."),
    ]
    return blocks + _choice_blocks(choices)


def _choice_blocks(choices: Path | None) -> list[Block]:
    """docs/choices.md, section by section (or a line saying where it was looked for)."""
    if choices is None or not choices.is_file():
        return [Paragraph(f"Our choices and departures are listed in docs/choices.md (not found at {choices}).")]
    blocks: list[Block] = [Paragraph(f"Our choices where the paper is silent, and our departures ({choices.name}):")]
    for title, bullets in read_choices(choices):
        blocks += [Heading(3, title), *(Paragraph(bullet) for bullet in bullets)]
    return blocks


def build_blocks(record: Record, paper: Paper, choices: Path | None = None) -> list[Block]:
    """The whole report."""
    commits = sorted({run.tags.get("git_commit", "") for run in record.evaluations})
    profiles = sorted({run.tags.get("profile", "") for run in record.evaluations})
    blocks: list[Block] = [
        Heading(1, TITLE),
        Paragraph(
            f"Profile {', '.join(profiles)}; git commit {', '.join(commits)}; MLflow store {record.uri}. "
            "Every number below is read back from MLflow; the paper's numbers come from reports/paper.yaml. "
            "Intervals: 95% bootstrap over episodes (queries, pairs, sequences), resampled within houses; "
            "differences of two methods on the same episodes are resampled paired."
        ),
        Heading(2, "The paper's claims"),
        Paragraph(CLAIM_RULE),
        Table(claims_table(record, paper)),
    ]
    names = [name for name in ORDER if record.runs_of(name)]
    names += sorted({run.experiment for run in record.evaluations} - set(names))
    for name in names:
        blocks += _experiment_blocks(record, name, paper)
    if any(run.curve for run in record.training):
        blocks += [
            Heading(2, "Training curves"),
            Image("training.png", _png(training_figure(record)), "training loss per network (MLflow)"),
            Paragraph("Training runs: " + ", ".join(f"{run.network} {run.run_id}" for run in record.training)),
        ]
    return blocks + _sweep_blocks(record) + _differences(record, choices)


def write_report(
    profile: str, paper: Paper, out_dir: Path, uri: str | None = None, choices: Path | None = None
) -> dict[str, str]:
    """Write `report.md` (figures beside it) and a self-contained `report.html` into `out_dir`; `choices`
    (docs/choices.md) closes its "Where we differ"."""
    record = collect(profile, uri)
    blocks = build_blocks(record, paper, choices)
    out_dir = Path(out_dir)
    markdown, page = out_dir / "report.md", out_dir / "report.html"
    write_markdown(blocks, markdown)
    write_html(blocks, page, TITLE)
    return {
        "markdown": str(markdown),
        "html": str(page),
        "experiments": str(len({r.experiment for r in record.evaluations})),
        "runs": str(len(record.evaluations)),
    }
