"""`ptm calibrate`: the local oracle C's own success against distance, and oracle L's curve fitted to it.

Section 4.1.2 labels L by the trained C's rollouts (1 = C reached the target), so the oracle L must
predict the oracle C it stands beside. On the training houses, start/target pairs are drawn on the
exploration sequences (targets at a uniform straight distance up to `calibration_max_distance_m`, at
most `calibration_max_gap_steps` steps apart); C starts at the start's true pose with the hint that the
map's temporal chain would give (the noisy odometry composed from start to target), and succeeds when
it comes within the success radius in `calibration_budget_steps` steps (Table 5's protocol). The curve
is fitted by `ptm.models.l_curve.fit_rollouts` and written to `<data>/calibration/oracle_l.json`.
"""

from __future__ import annotations

import logging
import zlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from ptm.config import Params
from ptm.data.observations import load_sequence
from ptm.data.track import Track, sample_pairs
from ptm.experiments.context import HouseContext
from ptm.experiments.factory import OracleComponents
from ptm.io import read_json, write_json_atomic
from ptm.models.components import Controller, PoseHint
from ptm.models.l_curve import CURVE_FILE, curve_fields, fit_rollouts, params_curve
from ptm.models.oracles import LCurve, LocalOracleController
from ptm.progress import quiet
from ptm.sim.geometry import Pose

if TYPE_CHECKING:
    from matplotlib.figure import Figure

LOG = logging.getLogger(__name__)
BIN_EDGES_M = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0)
THRESHOLDS = (0.6, 0.7, 0.8, 0.9, 0.95, 0.99, 0.995, 0.997, 0.998, 0.9985, 0.999)  # the paper's, and ours


def rollout(
    context: HouseContext,
    controller: Controller,
    start: Pose,
    target: Pose,
    hint: PoseHint | None,
    budget: int,
    radius: float,
    seed: int,
) -> tuple[bool, int]:
    """Run C from `start` towards `target` for at most `budget` steps: (came within `radius`, steps taken)."""
    world = context.world(seed)
    observation = world.reset(start)
    controller.reset()
    goal = context.observe(target)
    for _ in range(budget):
        if world.pose.distance(target) <= radius:
            return True, world.steps
        observation, odometry = world.step(controller.act(observation, goal, hint))
        hint = hint.after(odometry) if hint is not None else None
    return world.pose.distance(target) <= radius, world.steps


def pair_outcomes(
    params: Params,
    context: HouseContext,
    controller: LocalOracleController,
    track: Track,
    start: int,
    end: int,
    seed: int,
) -> list[dict[str, Any]]:
    """C's rollouts from step `start` to step `end` of a sequence, with the odometry hint and without it."""
    here, there = track.pose(start), track.pose(end)
    g, e = context.truth.travel_distances(np.array([[here.x, here.y]]), np.array([[there.x, there.y]]))
    relative = track.odometry_between(start, end)
    out = []
    for with_hint in (True, False):
        hint = PoseHint.towards(relative) if with_hint else None
        reached, steps = rollout(
            context,
            controller,
            here,
            there,
            hint,
            params.oracle.calibration_budget_steps,
            params.nav.success_radius_m,
            seed,
        )
        out.append(
            {
                "house": context.name,
                "pair": seed,
                "start": start,
                "target": end,
                "geodesic_m": float(g[0]),
                "straight_m": float(e[0]),
                "hint": with_hint,
                "reached": reached,
                "steps": steps,
            }
        )
    return out


def measure_success(params: Params, data_dir: Path, houses: list[str], progress: bool = True) -> pd.DataFrame:
    """One row per pair: house, distances, with and without the hint, and whether C reached the target."""
    oracle, rows_out = params.oracle, []
    disable = not progress or quiet()
    bar = tqdm(total=len(houses) * oracle.calibration_pairs_per_house, desc="calibrate C", disable=disable)
    for house in houses:
        context = HouseContext.open(
            params,
            data_dir,
            house,
            with_pixels=False,
            curves=(params_curve(params), params_curve(params, hint=False)),
            components=OracleComponents(params),
        )
        try:
            rng = np.random.default_rng(np.random.SeedSequence(params.seed, spawn_key=(41, zlib.crc32(house.encode()))))
            controller = context.oracle_controller()
            sequences = params.explore.sequences_per_house
            number = 0
            for sequence in range(sequences):
                track = Track.of(load_sequence(context.explore_dir, house, sequence))
                count = len(range(sequence, oracle.calibration_pairs_per_house, sequences))
                for start, end in sample_pairs(
                    track, count, oracle.calibration_max_distance_m, oracle.calibration_max_gap_steps, rng
                ):
                    rows_out += pair_outcomes(params, context, controller, track, start, end, seed=number)
                    number += 1
                    bar.update()
        finally:
            context.close()
    bar.close()
    return pd.DataFrame(rows_out)


def binned(frame: pd.DataFrame, curve: LCurve | None = None) -> pd.DataFrame:
    """Success rate per distance bin (and the curve's mean prediction there)."""
    frame = frame.assign(bin=pd.cut(frame["geodesic_m"], BIN_EDGES_M, right=False))
    table = (
        frame.groupby("bin", observed=True)
        .agg(pairs=("reached", "size"), success=("reached", "mean"), mean_geodesic_m=("geodesic_m", "mean"))
        .reset_index()
    )
    if curve is not None:
        predicted = curve(frame["geodesic_m"].to_numpy(), frame["straight_m"].to_numpy())
        table["predicted"] = frame.assign(p=predicted).groupby("bin", observed=True)["p"].mean().to_numpy()
    table["bin"] = table["bin"].astype(str)
    return table


def calibrate(params: Params, data_dir: Path, progress: bool = True) -> dict[str, Any]:
    """Measure C on the training houses, fit L's curve, write `<data>/calibration/oracle_l.json`; the summary."""
    index = read_json(Path(data_dir) / "envs" / "index.json", "envs index (run `ptm envs`)")
    frame = measure_success(params, Path(data_dir), index["splits"]["train"], progress)
    hinted, blind = frame[frame["hint"]], frame[~frame["hint"]]
    curve = fit_rollouts(hinted, params_curve(params))
    unhinted = fit_rollouts(blind, params_curve(params, hint=False))
    summary: dict[str, Any] = {
        "curve": curve_fields(curve),
        "curve_without_hint": curve_fields(unhinted),
        "pairs": int(len(hinted)),
        "houses": index["splits"]["train"],
        "budget_steps": params.oracle.calibration_budget_steps,
        "success_radius_m": params.nav.success_radius_m,
        "radius_m_at_threshold": {f"{threshold:g}": round(curve.radius(threshold), 3) for threshold in THRESHOLDS},
        "success_with_hint": binned(hinted, curve).to_dict(orient="records"),
        "success_without_hint": binned(blind, unhinted).to_dict(orient="records"),
        "table5_like": table5_like(frame),
    }
    write_json_atomic(Path(data_dir) / "calibration" / CURVE_FILE, summary)
    LOG.info("oracle L fitted on %d pairs: %s", len(hinted), summary["curve"])
    return {"summary": summary, "pairs": frame, "curves": (curve, unhinted)}


def table5_like(
    frame: pd.DataFrame, centres: tuple[float, ...] = (0.5, 1.0, 3.0, 5.0), tolerance: float = 0.2
) -> list[dict[str, Any]]:
    """Success with and without the hint for straight distances within +-0.2 m of Table 5's goal distances."""
    out = []
    for centre in centres:
        near = frame[(frame["straight_m"] - centre).abs() <= tolerance]
        for with_hint in (True, False):
            chosen = near[near["hint"] == with_hint]
            out.append(
                {
                    "distance_m": centre,
                    "hint": with_hint,
                    "pairs": int(len(chosen)),
                    "success": float(chosen["reached"].mean()) if len(chosen) else None,
                }
            )
    return out


def success_by_distance_figure(frame: pd.DataFrame, curves: tuple[LCurve, LCurve]) -> Figure:
    """Measured success of C (with and without the hint) against distance, and the fitted L curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6, 4), dpi=110)
    grid = np.linspace(0.0, BIN_EDGES_M[-1], 200)
    for with_hint, label, fitted in (
        (True, "C with hint: PTM's L", curves[0]),
        (False, "C without hint: SPTM's L", curves[1]),
    ):
        table = binned(frame[frame["hint"] == with_hint])
        (line,) = axes.plot(
            table["mean_geodesic_m"], table["success"], marker="o", linestyle="none", label=f"measured, {label}"
        )
        axes.plot(grid, fitted(grid, grid), color=line.get_color(), label="fitted curve (no detour)")
    axes.set_xlabel("travel distance to target (m)")
    axes.set_ylabel("success within budget")
    axes.set_ylim(-0.02, 1.02)
    axes.set_title("Oracle L calibrated to the local oracle C")
    axes.legend(fontsize=8)
    figure.tight_layout()
    return figure
