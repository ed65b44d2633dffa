"""`ptm bench build-map`: build a PTM (and SPTM's graph) from one exploration of a profile's house."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from ptm.config import Params
from ptm.data.explore import explore_house
from ptm.data.truth import house_truth
from ptm.experiments.common import ptm_builder, sptm_map
from ptm.experiments.context import HouseContext
from ptm.experiments.factory import OracleComponents
from ptm.models.l_curve import params_curve
from ptm.sim.envs import write_textures
from ptm.sim.house import generate_house, house_name, save_house


def bench_build_map(params: Params, steps: int) -> dict[str, Any]:
    """Seconds to build each map from a `steps`-long exploration (oracle L on the params curve, R), with the sizes."""
    params = params.model_copy(
        update={
            "explore": params.explore.model_copy(
                update={
                    "sequence_length": steps,
                    "lengths": (steps,),
                    "sequences_per_house": 1,
                    "trajectories_per_house": 0,
                }
            )
        }
    )
    with tempfile.TemporaryDirectory(prefix="ptm-bench-map-") as work:
        data = Path(work)
        textures = write_textures(params, data / "envs")
        name = house_name("test", 0)
        spec, grid = generate_house(params.world, params.seed, "test", 0, textures["test"], data / "envs")
        save_house(data / "envs", spec, grid)
        explore_house(params, data / "envs", data / "explore", name)
        house_truth(params, data, name)
        context = HouseContext.open(
            params,
            data,
            name,
            with_pixels=False,
            curves=(params_curve(params), params_curve(params, hint=False)),
            components=OracleComponents(params),
        )
        try:
            sequence = context.steps(0)
            theta = context.thresholds
            started = time.perf_counter()
            ptm = ptm_builder(context, theta.shortcut, theta.sparsify).build(sequence)
            ptm_seconds = time.perf_counter() - started
            started = time.perf_counter()
            sptm = sptm_map(context, sequence, 1.0)
            sptm_seconds = time.perf_counter() - started
        finally:
            context.close()
    return {
        "profile": params.profile,
        "steps": steps,
        "seconds": ptm_seconds,
        "vertices": len(ptm),
        "edges": ptm.graph.number_of_edges(),
        "sptm_seconds": sptm_seconds,
        "sptm_vertices": len(sptm),
        "sptm_edges": sptm.graph.number_of_edges(),
        "components": "oracle L (params curve), R",
        "target": {"seconds": "<= 60 for 2000 steps on tiny"},
    }
