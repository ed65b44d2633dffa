"""Every evaluator by name, with the builders its methods may name. An evaluator `X` is the function `X` of the
module `ptm/experiments/X.py` (dvc.yaml's `evaluate` stage depends on that file by the same convention);
adding one is that module and its entry here."""

from __future__ import annotations

import importlib
from typing import Any, Callable

EVALUATORS: dict[str, tuple[str, ...]] = {
    "navigation": ("ptm", "sptm"), "connectivity": ("ptm", "sptm"), "localization": ("ptm", "sptm"),
    "controller": ("c",), "vision": ("c",), "map_size": ("ptm", "sptm"), "maps": ("ptm", "sptm"),
}


def load_evaluator(name: str) -> Callable[..., Any]:
    """The function behind an evaluator name (its module imported now, not when a spec is read)."""
    if name not in EVALUATORS:
        raise KeyError(f"unknown evaluator {name!r} (have {', '.join(EVALUATORS)})")
    return getattr(importlib.import_module(f"ptm.experiments.{name}"), name)
