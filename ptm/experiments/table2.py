"""Table 2: connectivity of vertex pairs that are close in space (within r), by one edge and by two hops."""

from __future__ import annotations

from pathlib import Path

import networkx as nx
import numpy as np
import pandas as pd

from ptm.config import Params
from ptm.experiments.common import Evaluation, ptm_snapshots, sptm_map
from ptm.memory.graph import TopoMap, positions

RADII_M = (0.2, 0.5, 1.0)
PAPER = {  # connected pairs (%) at r = 0.2 / 0.5 / 1.0 m
    "SPTM": (32.3, 21.0, 3.5),
    "Ours theta_shortcut=0.8": (97.5, 89.0, 78.3),
    "Ours theta_shortcut=0.9": (96.8, 87.5, 64.2),
    "Ours theta_shortcut=0.95": (96.3, 81.5, 42.0),
}


def pair_connectivity(topo: TopoMap, radii: tuple[float, ...] = RADII_M) -> list[dict]:
    """For each r: pairs of vertices at most r apart (true positions), and how many an edge / two hops join."""
    vertices = topo.vertices
    xy = positions(topo)
    distance = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
    adjacency = nx.to_numpy_array(topo.graph, nodelist=vertices, weight=None) > 0
    two_hops = adjacency | ((adjacency.astype(np.float32) @ adjacency.astype(np.float32)) > 0)
    upper = np.triu(np.ones_like(adjacency), k=1)
    rows = []
    for radius in radii:
        pairs = upper & (distance <= radius)
        count = int(pairs.sum())
        rows.append({"r_m": radius, "pairs": count,
                     "connected_pct": 100.0 * adjacency[pairs].mean() if count else float("nan"),
                     "two_hop_pct": 100.0 * two_hops[pairs].mean() if count else float("nan")})
    return rows


def table2(params: Params, data_dir: Path) -> pd.DataFrame:
    """Table 2 as a DataFrame: maps from the longest exploration, pairs pooled over houses and sequences."""
    evaluation = Evaluation(params, Path(data_dir))
    length = max(params.explore.lengths)
    rows = []
    try:
        for context in evaluation.houses():
            for sequence, steps in evaluation.sequences(context):
                maps = {"SPTM": sptm_map(context, steps[:length], 1.0)}
                for shortcut in params.memory.shortcut_thresholds:
                    maps[f"Ours theta_shortcut={shortcut:g}"] = ptm_snapshots(
                        context, steps, shortcut, params.memory.sparsify_threshold, [length])[length]
                for method, topo in maps.items():
                    for row in pair_connectivity(topo):
                        rows.append({"method": method, "house": context.name, "sequence": sequence, **row})
    finally:
        evaluation.close()
    frame = pd.DataFrame(rows)
    frame["connected"] = frame["connected_pct"] * frame["pairs"] / 100.0
    frame["two_hop"] = frame["two_hop_pct"] * frame["pairs"] / 100.0
    table = frame.groupby(["method", "r_m"], sort=False)[["pairs", "connected", "two_hop"]].sum().reset_index()
    table["connected_pct"] = 100.0 * table["connected"] / table["pairs"].where(table["pairs"] > 0)
    table["two_hop_pct"] = 100.0 * table["two_hop"] / table["pairs"].where(table["pairs"] > 0)
    table["paper_connected_pct"] = [PAPER.get(method, (None,) * 3)[RADII_M.index(r)]
                                    for method, r in zip(table["method"], table["r_m"])]
    table["exploration_length"] = length
    table["components"] = "oracle L, R"
    return table.drop(columns=["connected", "two_hop"])
