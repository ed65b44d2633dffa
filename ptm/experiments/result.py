"""What an evaluation returns: the table, the units its headline averages, and its pictures.

`units` is what the report's bootstrap resamples: one row per episode, query or exploration sequence
(`n` = 1, `value` the unit's number), or per block of binary outcomes (`n` > 1, `value` the share of
successes). Every unit names its house, so resampling stays within houses.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from ptm.experiments.paper import Paper
from ptm.experiments.spec import ExperimentSpec

UNIT_COLUMNS = ("method", "setting", "house", "unit", "value", "n")


@dataclass
class Outcome:
    """What an evaluator returns: its table (one row per method and setting), the units its intervals
    resample, and the figures it draws (by file name)."""

    table: pd.DataFrame
    units: pd.DataFrame
    figures: dict[str, Any] = field(default_factory=dict)


@dataclass
class Result:
    """One experiment's outcome."""

    spec: ExperimentSpec
    table: pd.DataFrame
    units: pd.DataFrame
    figures: dict[str, Any] = field(default_factory=dict)

    def metrics(self) -> dict[str, dict[str, dict[str, dict[str, float | None]]]]:
        """{experiment: {method id: {headline: {setting: value}}}}: stable keys for DVC metrics."""
        spec = self.spec
        out: dict[str, dict[str, dict[str, float | None]]] = {}
        for method, setting, value in zip(self.table["method"], self.table[spec.key], self.table[spec.headline]):
            cell = None if value is None or value != value else round(float(value), 4)
            out.setdefault(str(method), {}).setdefault(spec.headline, {})[setting_label(setting)] = cell
        return {spec.name: out}


def setting_label(setting: float) -> str:
    """A setting as a key: 500, 0.2, 3."""
    return f"{float(setting):g}"


def with_labels(
    table: pd.DataFrame, spec: ExperimentSpec, paper: Paper, components: Callable[[Sequence[str]], str]
) -> pd.DataFrame:
    """Add each row's display label, the paper's number for its (method, setting) and the components
    (`components` names them from the roles a method hands to the oracles)."""
    table = table.copy()
    labels = {method.id: method.label for method in spec.methods}
    table.insert(1, "label", [labels[method] for method in table["method"]])
    table[f"paper_{spec.headline}"] = [
        paper.value(spec.name, method, setting) for method, setting in zip(table["method"], table[spec.key])
    ]
    by_method = {method.id: components(method.oracles) for method in spec.methods}
    table["components"] = [by_method[method] for method in table["method"]]
    return table


def units_frame(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """Units as a frame with the standard columns (n defaults to 1)."""
    frame = pd.DataFrame(rows, columns=list(UNIT_COLUMNS))
    frame["n"] = frame["n"].fillna(1).astype(int)
    return frame
