"""Can the frozen embeddings place a target that is in sight? `ptm diagnose target-locator`.

The local oracle C owes its navigation to one skill: once its target is in line of sight and close
(`oracle.c_sight_m`), it knows where the target is and stops trusting a hint that may be off by the
error of the last arrival (`ptm diagnose nav-trace --set oracle.c_sight_m=0.01` takes that skill away).
A learned C can only learn it if the two panoramas' embeddings tell where the target lies. This probe
asks them directly: for pairs of lattice nodes of one house, in line of sight and at most
`MAX_DISTANCE_M` apart, the agent facing a random heading, a head of C's shape (`ControlHead`: both
panoramas' views and their direction-by-direction cosines, no hint) is trained on the training houses to
regress the target's position in the agent's frame. The target's panorama is read either at a heading of
its own (`unaligned`, as C sees it) or at the agent's heading (`aligned`: as it looks once R's estimate
of the rotation between the two turns it). Each locator is scored on the training and the test houses,
by distance band, against the constant that best fits the training labels (their mean), as median
position error and median bearing error. A locator no better than the constant on the test houses has
nothing to teach C there. Beside them, `flow` scores the visual fix's bearing (`ptm.models.flow_bearing`,
nothing trained, the window `nav.fix.flow_window_deg`) on aligned pairs of the training, validation and
test houses, against the constant bearing straight ahead."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from ptm.config import Params
from ptm.learn.locator_pairs import MAX_DISTANCE_M, flow_pairs, house_pairs, sighted_split
from ptm.models.flow_bearing import flow_bearing
from ptm.models.networks import ControlHead
from ptm.sim.geometry import wrap_angle

BANDS_M = ((0.0, 1.0), (1.0, 1.5), (1.5, 2.0))
EPOCHS = 15
FLOW_PAIRS = 1000  # sighted pairs per house the flow bearing is scored on
BATCH = 256


def train_locator(
    agents: torch.Tensor,
    targets: torch.Tensor,
    where: torch.Tensor,
    hidden: int,
    learning_rate: float,
    seed: int,
    epochs: int = EPOCHS,
) -> ControlHead:
    """A `ControlHead` regressing `where` (N, 2) from the direction embeddings (N, directions, D), in eval mode."""
    torch.manual_seed(seed)
    head = ControlHead(agents.shape[1], agents.shape[2], 2, 0, hidden, raw=True)
    optimizer = torch.optim.Adam(head.parameters(), lr=learning_rate)
    generator = torch.Generator().manual_seed(seed)
    for _ in range(epochs):
        head.train()
        order = torch.randperm(len(where), generator=generator)
        for start in range(0, len(order) - BATCH + 1, BATCH):
            batch = order[start : start + BATCH]
            loss = nn.functional.smooth_l1_loss(head(agents[batch], targets[batch]), where[batch])
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    return head.eval()


def locator_scores(
    head: ControlHead, constant: torch.Tensor, agents: torch.Tensor, targets: torch.Tensor, where: torch.Tensor
) -> dict[str, Any]:
    """Per distance band (`BANDS_M`): pairs, the head's and the constant's median position error, the head's
    median bearing error."""
    with torch.no_grad():
        predicted = head(agents, targets)
    error, baseline = (predicted - where).norm(dim=1), (constant - where).norm(dim=1)
    turn = torch.atan2(predicted[:, 1], predicted[:, 0]) - torch.atan2(where[:, 1], where[:, 0])
    bearing = torch.rad2deg(torch.atan2(torch.sin(turn), torch.cos(turn))).abs()
    distance, out = where.norm(dim=1), {}
    for low, high in BANDS_M:
        band = (distance > low) & (distance <= high)
        some = bool(band.any())
        out[f"{low:g}-{high:g}"] = {
            "pairs": int(band.sum()),
            "median_error_m": float(error[band].median()) if some else None,
            "constant_median_error_m": float(baseline[band].median()) if some else None,
            "median_bearing_error_deg": float(bearing[band].median()) if some else None,
        }
    return out


def flow_scores(agents: np.ndarray, targets: np.ndarray, where: np.ndarray, window: int) -> dict[str, Any]:
    """Per distance band (`BANDS_M`): pairs, `flow_bearing`'s median bearing error and a constant bearing's
    (straight ahead), in degrees."""
    estimates = np.array([flow_bearing(agent, target, window) for agent, target in zip(agents, targets)])
    truth = np.arctan2(where[:, 1], where[:, 0])
    error = np.degrees(np.abs([wrap_angle(float(turn)) for turn in estimates - truth]))
    ahead, distance, out = np.degrees(np.abs(truth)), np.hypot(where[:, 0], where[:, 1]), {}
    for low, high in BANDS_M:
        band = (distance > low) & (distance <= high)
        some = bool(band.any())
        out[f"{low:g}-{high:g}"] = {
            "pairs": int(band.sum()),
            "median_bearing_error_deg": float(np.median(error[band])) if some else None,
            "constant_median_bearing_error_deg": float(np.median(ahead[band])) if some else None,
        }
    return out


def target_locator_diagnosis(params: Params, data_dir: Path, per_house: int = 15000) -> dict[str, Any]:
    """Per reading of the target's panorama (`unaligned`: at its own heading; `aligned`: at the agent's), split
    and distance band: the locator's and the constant's median position error, the bearing error; and `flow`:
    the flow bearing's median bearing error on `FLOW_PAIRS` aligned pairs per house of every split."""
    out: dict[str, Any] = {"max_distance_m": MAX_DISTANCE_M}
    for name, aligned in (("unaligned", False), ("aligned", True)):
        train = sighted_split(params, data_dir, "train", per_house, params.seed, aligned)
        test = sighted_split(params, data_dir, "test", max(1, per_house // 5), params.seed + 1, aligned)
        agents, targets, where = train
        head = train_locator(agents, targets, where, params.networks.hidden, params.training.learning_rate, params.seed)
        constant = train[2].mean(0, keepdim=True)
        out[name] = {
            "pairs": {"train": int(len(train[2])), "test": int(len(test[2]))},
            **{split: locator_scores(head, constant, *pairs) for split, pairs in (("train", train), ("test", test))},
        }
    out["flow"] = {}
    for split in ("train", "val", "test"):
        pairs = house_pairs(
            params,
            data_dir,
            split,
            params.seed + 3,
            lambda table, truth, rng: flow_pairs(table, truth, FLOW_PAIRS, rng),
        )
        rows, turned, placed = (part.numpy() for part in pairs)
        out["flow"][split] = flow_scores(rows, turned, placed, params.flow_window_bins)
    return out
