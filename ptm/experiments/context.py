"""Everything an experiment needs about one house: scene, truth, observations, oracle components."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ptm.config import Params
from ptm.data.ground_truth import GroundTruth
from ptm.data.lattice import build_lattice
from ptm.data.obs_store import ObservationStore
from ptm.data.observations import Step, load_sequence, sequence_steps
from ptm.models.oracles import OracleController, OracleReachability, OracleRotation
from ptm.nav.world import NavWorld
from ptm.sim.house import load_house
from ptm.sim.motion import MotionModel
from ptm.sim.scene import Scene


@dataclass
class HouseContext:
    """One test house, opened for experiments."""

    params: Params
    name: str
    scene: Scene
    truth: GroundTruth
    store: ObservationStore | None
    explore_dir: Path

    @classmethod
    def open(cls, params: Params, data_dir: Path, name: str, with_pixels: bool = True) -> "HouseContext":
        """Load the house, its store (when `with_pixels`) and the geodesic table."""
        envs = Path(data_dir) / "envs"
        spec, grid = load_house(envs, name)
        scene = Scene(spec, envs, params.world.agent_radius_m, params.world.agent_height_m, params.camera.renderer)
        store = ObservationStore.open(Path(data_dir) / "obs" / name) if with_pixels else None
        lattice = store.lattice if store is not None else build_lattice(grid, params.render.lattice_spacing_m)
        return cls(params, name, scene, GroundTruth.build(grid, lattice), store, Path(data_dir) / "explore")

    def steps(self, sequence: int, length: int | None = None) -> list[Step]:
        """The first `length` steps of an exploration sequence, with observations."""
        return sequence_steps(load_sequence(self.explore_dir, self.name, sequence), self.store, length)

    def oracle_reach(self, narrow: bool = False, seed: int = 0) -> OracleReachability:
        """L_oracle for panoramas, or for SPTM's narrow view."""
        oracle = self.params.oracle
        return OracleReachability(self.truth, oracle.reach_m, oracle.width_m, oracle.max_probability,
                                  oracle.detour_scale_m,
                                  self.params.camera.sptm_fov_deg if narrow else None, oracle.l_noise_std,
                                  np.random.default_rng(seed))

    def oracle_rotation(self, seed: int = 0) -> OracleRotation:
        """R_oracle."""
        return OracleRotation(noise_deg=self.params.oracle.r_noise_deg, rng=np.random.default_rng(seed))

    def oracle_controller(self) -> OracleController:
        """C_oracle."""
        return OracleController(self.truth, self.params.world, self.params.explore, self.params.motion)

    def world(self, seed: int) -> NavWorld:
        """A navigation world with its own motion noise stream."""
        return NavWorld(self.scene, MotionModel(self.params.motion, np.random.default_rng(seed)), self.store)

    def close(self) -> None:
        """Release the pybullet client."""
        self.scene.close()
