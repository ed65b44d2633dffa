"""The paper's tables and figures: name -> function, headline metrics and pictures of each."""

from __future__ import annotations

from typing import Any, Callable

import pandas as pd

VALUE_COLUMNS = {"table1": "success_pct", "table2": "connected_pct", "table3": "relative_path_pct",
                 "table4": "accuracy_pct", "table5": "success_pct", "figure5": "vertices_mean"}
KEY_COLUMNS = {"table1": "length", "table2": "r_m", "table3": "length", "table4": "length", "table5": "distance_m",
               "figure5": "length"}


def evaluator(name: str) -> Callable[..., pd.DataFrame]:
    """The function that computes table or figure `name`."""
    if name == "table1":
        from ptm.experiments.table1 import table1 as function
    elif name == "table2":
        from ptm.experiments.table2 import table2 as function
    elif name == "table3":
        from ptm.experiments.table3 import table3 as function
    elif name == "table4":
        from ptm.experiments.table4 import table4 as function
    elif name == "table5":
        from ptm.experiments.table5 import table5 as function
    elif name == "figure5":
        from ptm.experiments.figure5 import figure5 as function
    else:
        raise ValueError(f"unknown table {name!r}: expected one of {sorted(VALUE_COLUMNS)}")
    return function


def headline(name: str, table: pd.DataFrame) -> dict[str, dict[str, float]]:
    """{method: {key: value}}: the numbers a reader compares with the paper (DVC metrics)."""
    value, key = VALUE_COLUMNS[name], KEY_COLUMNS[name]
    out: dict[str, dict[str, float]] = {}
    for method, row_key, number in zip(table["method"], table[key], table[value]):
        out.setdefault(str(method), {})[f"{key}={row_key:g}"] = None if number != number else round(float(number), 4)
    return out


def figure_of(name: str, table: pd.DataFrame) -> Any | None:
    """A matplotlib figure for the figures (Figure 5), None for tables."""
    if name != "figure5":
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, (axes, cover) = plt.subplots(1, 2, figsize=(11, 4), dpi=110)
    for method, rows in table.groupby("method", sort=False):
        line, = axes.plot(rows["length"], rows["vertices_mean"], marker="o", markersize=3, label=method)
        if rows["vertices_std"].notna().any():
            axes.fill_between(rows["length"], rows["vertices_mean"] - rows["vertices_std"].fillna(0),
                              rows["vertices_mean"] + rows["vertices_std"].fillna(0), alpha=0.2)
        cover.plot(rows["length"], rows["coverage_pct"], marker="o", markersize=3, color=line.get_color(), label=method)
    axes.set_xlabel("exploration length (steps)")
    axes.set_ylabel("vertices in memory")
    axes.set_yscale("log")
    axes.set_title("Figure 5: map size against exploration length")
    axes.legend(fontsize=8)
    cover.set_xlabel("exploration length (steps)")
    cover.set_ylabel("coverage (%)")
    cover.set_title("explored places with a vertex within the localization radius")
    figure.suptitle(f"oracle L, R; elimination: {table['elimination'].iloc[0]}", fontsize=9)
    figure.tight_layout(rect=(0, 0, 1, 0.95))
    return figure
