"""The registries of the experiments: every evaluator and every navigation method, by name.

An evaluator `X` is the function `X` of the module `ptm/experiments/X.py` (dvc.yaml's `evaluate` stage
depends on that file by the same convention); adding one is that module and its entry in `EVALUATORS`,
with the builders its methods may name. A navigation method is a `ptm.experiments.methods.NavigationMethod`
named in `NAVIGATION_METHODS` as "module:attribute"; adding one is that object and its entry there, and
every map-building evaluator then takes it as a `builder`. Both registries load lazily, so a spec is read
without importing what runs it.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

NAVIGATION_METHODS: dict[str, str] = {
    "ptm": "ptm.experiments.methods:PTM",  # section 4: PTM's maps, its navigator
    "sptm": "ptm.experiments.methods:SPTM",  # Savinov et al. (2018), as their code builds and drives it
}
MAP_BUILDERS = tuple(NAVIGATION_METHODS)
CONTROLLER_BUILDERS = ("c",)  # a controller on its own (Table 5, the vision probes)

EVALUATORS: dict[str, tuple[str, ...]] = {
    "navigation": MAP_BUILDERS,
    "connectivity": MAP_BUILDERS,
    "localization": MAP_BUILDERS,
    "controller": CONTROLLER_BUILDERS,
    "vision": CONTROLLER_BUILDERS,
    "map_size": MAP_BUILDERS,
    "maps": MAP_BUILDERS,
}


def load_evaluator(name: str) -> Callable[..., Any]:
    """The function behind an evaluator name (its module imported now, not when a spec is read)."""
    if name not in EVALUATORS:
        raise KeyError(f"unknown evaluator {name!r} (have {', '.join(EVALUATORS)})")
    return getattr(importlib.import_module(f"ptm.experiments.{name}"), name)


def load_method(name: str) -> Any:
    """The `NavigationMethod` behind a builder name (its module imported now)."""
    if name not in NAVIGATION_METHODS:
        raise KeyError(f"unknown navigation method {name!r} (have {', '.join(NAVIGATION_METHODS)})")
    module, attribute = NAVIGATION_METHODS[name].split(":")
    return getattr(importlib.import_module(module), attribute)
