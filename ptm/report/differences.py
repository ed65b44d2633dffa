"""Where we differ from the paper: the scale, the noise reading and the parameters that carry a choice.

A parameter's explanation is its schema description (ptm.config), its value the one the run logged;
each evaluator's reading of its table is its module's docstring. Nothing here restates either.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from ptm.config import Params

SCALE = (
    "Simulator: procedurally generated houses rendered with pybullet's TinyRenderer, not Gibson / "
    "Stanford2D3DS reconstructions; houses, sequences, episodes and networks are smaller than the "
    "paper's on the CPU profiles (the `paper` profile restores its sizes)."
)

CHOICES = (
    "components",
    "world.test_houses",
    "explore.sequences_per_house",
    "nav.episodes_per_house",
    "nav.goal_distance_m",
    "nav.step_budget",
    "nav.localization.samples",
    "nav.weight",
    "nav.mix",
    "nav.localization.cross_check_tolerance_deg",
    "nav.fix.enabled",
    "nav.fix.bearing",
    "memory.elimination",
    "memory.min_gap",
    "motion.actuation_sigma_xy_m",
    "motion.odometry_sigma_xy_m",
    "motion.contact",
    "networks.embedding",
    "networks.heading_bins",
    "networks.l_directions",
    "networks.c_directions",
    "networks.c_raw_views",
    "training.encoder",
    "training.c.imitation.rounds",
    "training.c.actor_critic.updates",
    "training.c.actions",
    "training.l.label_pairs",
    "training.l.pretrain_samples",
    "training.table5_pairs_per_house",
    "oracle.l_curve",
    "oracle.l_follows",
    "oracle.r_overlap_m",
    "oracle.c_sight_m",
    "oracle.c_steer_tolerance_deg",
)


def description(key: str) -> str:
    """A parameter's schema description (`section.key`)."""
    model: Any = Params
    parts = key.split(".")
    for part in parts[:-1]:
        model = model.model_fields[part].annotation
    return model.model_fields[parts[-1]].description or ""


def evaluator_reading(evaluator: str) -> str:
    """The evaluator module's docstring, joined into one paragraph per blank line."""
    doc = importlib.import_module(f"ptm.experiments.{evaluator}").__doc__ or ""
    return "\n\n".join(" ".join(block.split()) for block in doc.strip().split("\n\n"))


def choices_path(params_path: str | Path) -> Path:
    """`docs/choices.md` beside the params file: our choices where the paper is silent, and our departures."""
    return Path(params_path).resolve().parent / "docs" / "choices.md"


def read_choices(path: Path) -> list[tuple[str, list[str]]]:
    """The sections of a choices file (its `## ` headings) with their bullets, each bullet's lines joined."""
    sections: list[tuple[str, list[str]]] = []
    for line in path.read_text().splitlines():
        if line.startswith("## "):
            sections.append((line[3:].strip(), []))
        elif sections and line.startswith("- "):
            sections[-1][1].append(line[2:].strip())
        elif sections and sections[-1][1] and line.startswith("  ") and line.strip():
            sections[-1][1][-1] += " " + line.strip()
    return sections
