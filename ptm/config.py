"""Typed, validated parameters: `params.yaml` base sections, a named profile's overrides, `--set` overrides.

The file holds a top-level `profile` (the one `dvc repro` uses), `seed`, one block per section and a
`profiles:` block whose entries override the sections. Every error names the file, the key and what was
expected, and nothing is silently ignored: an unknown key is an error.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
from pathlib import Path
from typing import Any, Literal, cast

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator, model_validator

from ptm.errors import InputError

SECTIONS = (
    "world",
    "motion",
    "camera",
    "render",
    "explore",
    "oracle",
    "networks",
    "training",
    "thresholds",
    "memory",
    "nav",
)


HOUSE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*")  # a house's folder under <data>: no '/', no '..'


class ParamsError(InputError):
    """A params file or override that does not fit the schema."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)  # no key means "unbounded"

    @field_validator("*", mode="before")
    @classmethod
    def _no_booleans_for_numbers(cls, value: Any, info: ValidationInfo) -> Any:
        """YAML's `true` is not a count or a length (pydantic would read it as 1)."""
        annotation = cls.model_fields[cast(str, info.field_name)].annotation  # a field validator: always a field's name
        if isinstance(value, bool) and annotation in (int, float):
            raise InputError(f"expected {'an integer' if annotation is int else 'a number'}, got a boolean")
        return value


class MeshScene(_Strict):
    """A user's triangle mesh imported as a house by `ptm envs` (experiments name it in `scenes`)."""

    file: str = Field(description="the .obj file, relative to the params file's folder")
    name: str = Field(pattern=r"^[a-z][a-z0-9_]*$", description="the house name it gets")
    up: Literal["z", "y"] = Field(default="z", description="which axis of the file points up")
    split: str = Field(default="mesh", pattern=r"^[a-z]+$", description="the envs index split it joins")
    floor_z: float | None = Field(default=None, description="floor height in the file (default: its lowest z)")


class WorldParams(_Strict):
    """Procedural houses, their occupancy grid and the agent's body (and imported meshes)."""

    train_houses: int = Field(ge=1, description="number of training houses")
    test_houses: int = Field(ge=1, description="number of test houses, disjoint layouts and textures")
    validation_houses: int = Field(
        ge=0,
        description="houses of the `val` split (sweeps tune on them, never on "
        "the test houses), disjoint layouts and textures",
    )
    min_area_m2: float = Field(gt=4, description="smallest house footprint")
    max_area_m2: float = Field(gt=4, description="largest house footprint")
    min_rooms: int = Field(ge=1)
    max_rooms: int = Field(ge=1)
    room_min_side_m: float = Field(ge=1.5, description="no room is narrower than this")
    corridor_width_m: float = Field(ge=0.0, description="0 disables corridors")
    door_width_m: float = Field(gt=0.4)
    extra_door_prob: float = Field(ge=0.0, le=1.0, description="chance of a door beyond the spanning tree")
    wall_height_m: float = Field(gt=1.0)
    wall_thickness_m: float = Field(gt=0.0, le=0.5)
    furniture_per_room: tuple[int, int] = Field(description="min and max large pieces per room")
    clutter_per_room: tuple[int, int] = Field(description="min and max small objects per room")
    textures_per_split: int = Field(ge=2, description="size of each split's texture bank")
    grid_resolution_m: float = Field(gt=0.0, le=0.25)
    agent_radius_m: float = Field(gt=0.0, le=1.0)
    agent_height_m: float = Field(gt=0.1)
    inflation_radius_m: float = Field(ge=0.0, description="cost-map inflation beyond the agent radius")
    inflation_weight: float = Field(ge=0.0, description="extra cost per cell right at the inflation edge")
    meshes: tuple[MeshScene, ...] = Field(default=(), description="meshes imported beside the generated houses")

    @model_validator(mode="after")
    def _ranges(self) -> WorldParams:
        if self.max_area_m2 < self.min_area_m2:
            raise InputError("max_area_m2 must be >= min_area_m2")
        if self.max_rooms < self.min_rooms:
            raise InputError("max_rooms must be >= min_rooms")
        for name in ("furniture_per_room", "clutter_per_room"):
            low, high = getattr(self, name)
            if not 0 <= low <= high:
                raise InputError(f"{name} must be [min, max] with 0 <= min <= max")
        return self


class MotionParams(_Strict):
    """Section 3: discrete actions with Gaussian actuation noise and a noisy odometry reading."""

    forward_m: float = Field(gt=0.0)
    turn_deg: float = Field(gt=0.0, lt=180.0)
    actuation_sigma_xy_m: float = Field(ge=0.0, description="paper: 'variance 0.03 m', read as std")
    actuation_sigma_theta_deg: float = Field(ge=0.0, description="paper: 'variance 3 degree', read as std")
    odometry_sigma_xy_m: float = Field(ge=0.0)
    odometry_sigma_theta_deg: float = Field(ge=0.0)
    collision_substep_m: float = Field(gt=0.0, le=0.25)
    contact: Literal["stop", "slide"] = Field(
        description="at contact forward motion stops, or slides along the blocking axis (habitat-sim's default)"
    )


class CameraParams(_Strict):
    """Panoramic camera (cylindrical, heading at the centre column) and the views cut from it."""

    pano_height: int = Field(ge=8)
    pano_width: int = Field(ge=16)
    render_views: int = Field(ge=3, le=12, description="pinhole renders stitched into one panorama")
    view_size: int = Field(ge=8, description="side of the square 120-degree views the networks see")
    view_fov_deg: float = Field(gt=0.0, le=180.0)
    network_views: int = Field(ge=1, le=8, description="paper: 4 views spaced by 90 degrees")
    sptm_fov_deg: float = Field(gt=0.0, le=180.0, description="the narrow forward view of SPTM")
    camera_height_m: float = Field(gt=0.0)
    near_m: float = Field(gt=0.0)
    far_m: float = Field(gt=0.0)
    renderer: Literal["tiny", "egl"]

    @model_validator(mode="after")
    def _near_before_far(self) -> CameraParams:
        if self.near_m >= self.far_m:
            raise InputError(f"near_m {self.near_m} must be below far_m {self.far_m}")
        return self


class RenderParams(_Strict):
    """The observation store: one panorama per lattice position."""

    lattice_spacing_m: float = Field(gt=0.0)
    chunk_size: int = Field(ge=1, description="panoramas per compressed store file")
    workers: int = Field(ge=1)
    compress_level: int = Field(ge=0, le=9)


class ExploreParams(_Strict):
    """Section 5: exploration sequences and expert trajectories."""

    sequences_per_house: int = Field(ge=1, description="exploration sequences per house (paper: 100 per test house)")
    sequence_length: int = Field(ge=10)
    lengths: tuple[int, ...] = Field(min_length=1, description="exploration lengths evaluated (prefixes)")
    explored_radius_m: float = Field(gt=0.0, description="cells this close to a visited pose count as explored")
    trajectories_per_house: int = Field(ge=0)
    min_trajectory_distance_m: float = Field(gt=0.0)
    max_trajectory_steps: int = Field(ge=10)
    goal_tolerance_m: float = Field(gt=0.0)
    lookahead_m: float = Field(gt=0.0, description="the expert steers towards the path point this far ahead")

    @model_validator(mode="after")
    def _lengths(self) -> ExploreParams:
        if max(self.lengths) > self.sequence_length:
            raise InputError("every entry of lengths must be <= sequence_length")
        return self


class OracleParams(_Strict):
    """Ground-truth components (ptm.models.oracles), each as limited as the network it stands for."""

    l_curve: Literal["fitted", "params"] = Field(
        description="L's curve: fitted to the local oracle C's success by `ptm calibrate`, or the one below"
    )
    l_follows: Literal["driving_c", "local_oracle_c"] = Field(
        description="beside a learned C, L's curve is fitted to that C's own rollouts (`ptm train l`), or it stays"
        " the local oracle C's"
    )
    max_probability: float = Field(gt=0.0, le=1.0, description="params curve: L's ceiling p_max (and the fit's start)")
    reach_m: float = Field(gt=0.0, description="params curve: geodesic distance where L = p_max / 2")
    width_m: float = Field(gt=0.0, description="params curve: logistic width")
    detour_scale_m: float = Field(
        gt=0.0, description="L falls by e for each such metre of detour over the straight line"
    )
    nohint_reach_m: float = Field(gt=0.0, description="params curve of L for C without the hint (SPTM's)")
    nohint_width_m: float = Field(gt=0.0, description="its logistic width")
    l_noise_std: float = Field(ge=0.0, le=1.0)
    r_noise_deg: float = Field(ge=0.0)
    r_overlap_m: float = Field(gt=0.0, description="R is exact only for panoramas in line of sight this close")
    c_sense_m: float = Field(gt=0.0, description="C knows the occupancy within this radius of itself")
    c_sight_m: float = Field(gt=0.0, description="C places a target in line of sight this close (a visual match)")
    c_steer_tolerance_deg: float = Field(
        gt=0.0,
        le=90.0,
        description="C goes forward while its path lies within this of its heading, else it turns (at least half "
        "of motion.turn_deg)",
    )
    calibration_pairs_per_house: int = Field(ge=1, description="start/target pairs per training house")
    calibration_budget_steps: int = Field(ge=1, description="steps C gets per pair (Table 5: 30)")
    calibration_max_distance_m: float = Field(gt=0.0, description="pairs are drawn up to this straight distance")
    calibration_max_gap_steps: int = Field(ge=1, description="pairs lie at most this many exploration steps apart")


class SPTMNetworkParams(_Strict):
    """SPTM's retrieval and locomotion networks."""

    horizon_steps: int = Field(ge=1, description="retrieval: frames this close in time are positives (SPTM: 20)")
    negative_gap_steps: int = Field(ge=1, description="retrieval: negatives at least this far apart (SPTM: 100)")
    action_horizon: int = Field(
        ge=1, description="locomotion: the waypoint frame is up to this many steps ahead (SPTM: 5)"
    )
    retrieval_top: Literal["siamese", "concat"] = Field(
        default="siamese",
        description="the retrieval network over the frozen encoder's two views: siamese features "
        "[a; b; a * b; |a - b|], or their concatenation (SPTM's top over its end-to-end encoder)",
    )
    frames: Literal["every_run", "first_sequence"] = Field(
        default="every_run",
        description="what SPTM's networks learn from in each training house: every exploration sequence and "
        "expert trajectory, or its first exploration sequence alone",
    )
    encoder: Literal["shared", "own"] = Field(
        default="shared",
        description="what SPTM's networks see through: the shared frozen encoder's cached embeddings, or an "
        "encoder of each network's own, trained end to end on pixels with its task (started from the shared "
        "encoder's weights); navigation then reads that network's own embedding cache",
    )


class NetworkParams(_Strict):
    """Sizes of the networks of section 4.1 (paper: 128 x 128 views, 1024-d embeddings)."""

    embedding: int = Field(ge=8, description="encoder output per view (paper: 1024)")
    encoder_width: int = Field(ge=4, description="channels of the first of the five convolutions")
    hidden: int = Field(ge=8, description="width of the heads' fully connected layers (the paper does not say)")
    heading_bins: int = Field(
        ge=4,
        description="embedding cache: view directions per lattice node (a multiple of "
        "4); 64 = 5.6 degrees, R's third-round spacing",
    )
    l_directions: int = Field(
        ge=1,
        description="L compares two panoramas direction by direction (cosines at every "
        "rotation) over this many evenly spaced view directions (a divisor of heading_bins)",
    )
    c_directions: int = Field(
        ge=4,
        description="C compares its panorama with the target's over this many evenly "
        "spaced view directions each (a multiple of 4 dividing heading_bins; "
        "every (directions / 4)-th is one of the paper's four views)",
    )
    c_raw_views: bool = Field(
        description="C also takes the two panoramas' four network views as they "
        "are (the paper's input), beside their comparison"
    )
    c_depth_weight: float = Field(
        ge=0.0,
        description="C reads each of its directions' free distances (encoder_depth_bins bearings, capped at "
        "encoder_depth_max_m) through a linear layer trained beside imitation with this weight (0: off; ours)",
    )
    r_rounds: int = Field(ge=1, le=4, description="R's narrowing rounds (paper: 3, to about 3 degrees)")
    r_matched_views: int = Field(
        ge=1,
        description="R estimates by matching this many evenly spaced views of the "
        "other panorama each round, their scores summed (paper: 1, "
        "'1 from the other'; it trains on 1; a divisor of heading_bins)",
    )
    r_pair_distance_m: float = Field(
        gt=0.0, description="R (and the encoder) train on pairs in line of sight this close (paper: 'close by')"
    )
    contrastive_weight: float = Field(
        ge=0.0,
        description="encoder training: weight of the InfoNCE loss that pulls "
        "R's matching views together (0: R's loss alone)",
    )
    encoder_reach_weight: float = Field(
        ge=0.0,
        description="encoder training: weight of a second task, L's "
        "pretraining curve on lattice pairs through a comparison "
        "head that is then dropped (0: off, our addition)",
    )
    encoder_depth_weight: float = Field(
        ge=0.0,
        description="encoder training: weight of a depth task, each view's "
        "floor-level free distance at encoder_depth_bins bearings "
        "through a linear head (0: off; our addition)",
    )
    encoder_depth_bins: int = Field(ge=1, description="encoder depth task: bearings per view, left edge to right")
    encoder_depth_max_m: float = Field(gt=0.0, description="encoder depth task: distances are capped here (metres)")
    sptm: SPTMNetworkParams

    @model_validator(mode="after")
    def _bins(self) -> NetworkParams:
        if self.heading_bins % 4:
            raise InputError("heading_bins must be a multiple of 4 (the four views lie 90 degrees apart)")
        if self.heading_bins % self.l_directions:
            raise InputError(f"l_directions ({self.l_directions}) must divide heading_bins ({self.heading_bins})")
        if self.c_directions % 4 or self.heading_bins % self.c_directions:
            raise InputError(
                f"c_directions ({self.c_directions}) must be a multiple of 4 dividing heading_bins "
                f"({self.heading_bins})"
            )
        if self.heading_bins % self.r_matched_views:
            raise InputError(f"r_matched_views ({self.r_matched_views}) must divide heading_bins ({self.heading_bins})")
        if self.heading_bins % 4**self.r_rounds:
            raise InputError(
                f"heading_bins must be a multiple of 4 ** r_rounds = {4**self.r_rounds} (each round narrows by 4)"
            )
        return self


class ImitationParams(_Strict):
    """C imitating the local oracle C (DAgger; our addition) before actor-critic."""

    rounds: int = Field(ge=0, description="DAgger rounds before actor-critic (0: none); round 0 lets the teacher drive")
    steps: int = Field(ge=1, description="env steps labelled by the teacher per round")
    epochs: int = Field(ge=1, description="passes over the aggregated labels per round")
    mix: float = Field(
        ge=0.0, le=1.0, description="round r lets the teacher drive a step with probability mix ** r (DAgger's beta)"
    )
    validation_steps: int = Field(
        ge=0,
        description="steps C drives alone on the validation houses after each round, labelled by the teacher: "
        "val_accuracy is its held-out agreement (0: none)",
    )


class ActorCriticParams(_Strict):
    """C's actor-critic (section 4.1.1): updates, validation, the reward and the tasks' hint."""

    updates: int = Field(
        ge=0, description="updates (each over rollout_steps x training.c.envs steps; 0: imitation alone)"
    )
    critic_warmup: int = Field(
        ge=0, description="updates that train the value alone first (the head's last layer alone)"
    )
    validation_pairs: int = Field(
        ge=0,
        description="validation-house pairs C drives alone; the update with the highest success on them is kept "
        "(0: none, the last update is kept)",
    )
    validation_every: int = Field(ge=1, description="updates between two validations")
    grad_clip: float = Field(ge=0.0, description="gradient norm clip (0: none)")
    success_bonus: float = Field(
        ge=0.0, description="reward on reaching the target, beside the paper's reduction of the distance (0: none)"
    )
    step_cost: float = Field(ge=0.0, description="reward taken off every step (0: none)")
    reward: Literal["euclidean", "geodesic"] = Field(
        description="the progress rewarded: the reduction of the straight distance to the target (the paper's) or "
        "of the distance a controller must cover (straight in line of sight, else the geodesic)"
    )
    collision_cost: float = Field(ge=0.0, description="reward taken off a step that meets an obstacle (0: none)")
    rollout_steps: int = Field(ge=1)
    hint_noise_deg: float = Field(
        ge=0.0,
        description="the hint's first bearing is turned by Gaussian noise of this deviation (0: odometry's alone)",
    )
    hint_offset_m: float = Field(
        ge=0.0,
        description="the hint's first estimate is measured from a point this far off the agent per axis (Gaussian)",
    )
    gamma: float = Field(gt=0.0, le=1.0)
    entropy: float = Field(ge=0.0)


class ControlTrainingParams(_Strict):
    """C's training: its local-control tasks, then imitation and actor-critic."""

    envs: int = Field(ge=1, description="local-control tasks run side by side (imitation and actor-critic)")
    budget_steps: int = Field(ge=1, description="steps per local-control task (Table 5: 30)")
    max_distance_m: float = Field(gt=0.0, description="start and target lie at most this far apart")
    actions: Literal["sample", "argmax"] = Field(
        description="how a learned C (and SPTM's locomotion network) acts wherever it runs (navigation, Table 5, "
        "L's labels): an action drawn from its softmax, as actor-critic trained it, or the most probable"
    )
    imitation: ImitationParams
    actor_critic: ActorCriticParams

    @model_validator(mode="after")
    def _c_trains(self) -> ControlTrainingParams:
        if self.imitation.rounds == 0 and self.actor_critic.updates == 0:
            raise InputError(
                "imitation.rounds and actor_critic.updates are both 0: C would not train at all (set one above 0)"
            )
        return self

    @property
    def samples_actions(self) -> bool:
        """Whether a learned C draws its actions from its softmax (`actions: sample`)."""
        return self.actions == "sample"


class ReachTrainingParams(_Strict):
    """L's training: pretraining on the oracle L's curve, then C's own rollouts, then its calibration."""

    label_pairs: int = Field(ge=8, description="pairs rolled out with the trained C to label L")
    pretrain_samples: int = Field(
        ge=0, description="pairs labelled by the oracle L's curve that L learns from before C's own labels (0: none)"
    )
    target_headings: int = Field(
        ge=0,
        description="extra copies of each label with the target's heading redrawn (the label does not depend on it)",
    )
    calibration_pairs: int = Field(
        ge=0,
        description="pairs rolled out with the trained C on the validation houses to calibrate L's scores as C's "
        "success probability (Platt scaling; 0: L's raw sigmoid, and thresholds.learned must be chosen for it)",
    )
    far_fraction: float = Field(
        ge=0.0, le=1.0, description="share of L's pairs joining any two frames of a sequence, not only nearby ones"
    )


class LocatorTrainingParams(_Strict):
    """C's visual fix (ours): its locator's training."""

    pairs_per_house: int = Field(ge=8, description="sighted lattice pairs per training house")
    epochs: int = Field(ge=1)


class TrainingParams(_Strict):
    """How the networks are trained (Lightning): data sizes, optimisation and the hardware."""

    encoder: Literal["frozen", "end_to_end"] = Field(
        description="frozen: train the encoder once, cache embeddings, train heads on them; end_to_end: heads "
        "train through the encoder on pixels (GPU machines)"
    )
    encoder_samples: int = Field(ge=8, description="pixel pairs per encoder epoch")
    encoder_epochs: int = Field(ge=1)
    head_samples: int = Field(ge=8, description="pairs per epoch for the R, L and SPTM heads")
    head_epochs: int = Field(ge=1)
    patience: int = Field(
        default=1,
        ge=0,
        description="epochs without a lower validation loss before a network with a "
        "validation set stops; the best epoch's weights are kept (0: every epoch, the last kept)",
    )
    batch_size: int = Field(ge=2)
    learning_rate: float = Field(gt=0.0)
    c: ControlTrainingParams
    l: ReachTrainingParams  # noqa: E741 (the network L, named as `ptm train l` names it)
    locator: LocatorTrainingParams
    table5_pairs_per_house: int = Field(ge=1, description="Table 5 (paper: 2,000 per test house)")
    accelerator: str = Field(description="Lightning accelerator: cpu, gpu, auto")
    devices: int | str = Field(description="Lightning devices: a count or 'auto'")
    strategy: str = Field(description="Lightning strategy: auto, ddp, ...")
    num_nodes: int = Field(ge=1)
    precision: str = Field(description="Lightning precision: 32-true, 16-mixed, bf16-mixed")
    threads: int = Field(
        default=0,
        ge=0,
        description="torch threads of a training process (0: torch's default, one per core); a count of its own "
        "gives the same weights on any machine, since torch's sums round by how they are split over threads",
    )


class Thresholds(_Strict):
    """theta_shortcut, theta_sparsify and theta_reach where a table does not vary them (in L's units)."""

    shortcut: float = Field(gt=0.0, lt=1.0, description="theta_shortcut")
    sparsify: float = Field(gt=0.0, lt=1.0, description="theta_sparsify")
    reach: float = Field(gt=0.0, lt=1.0, description="theta_reach")


class RadiusThresholds(_Strict):
    """The oracle's thresholds as distances: each becomes the fitted oracle L's value at that straight-line
    distance (`HouseContext.thresholds`), so a refit of the curve keeps what they mean."""

    shortcut_m: float = Field(gt=0.0, description="theta_shortcut: L at this distance")
    sparsify_m: float = Field(gt=0.0, description="theta_sparsify: L at this distance")
    reach_m: float = Field(gt=0.0, description="theta_reach: L at this distance")


class ThresholdParams(_Strict):
    """One set of thresholds per component kind: an L's probabilities mean different distances."""

    oracle: RadiusThresholds
    learned: Thresholds


class SPTMMemoryParams(_Strict):
    """SPTM's memory, as its code builds it."""

    subsampling: int = Field(ge=1, description="SPTM keeps every n-th exploration frame (SPTM: 4)")
    shortcuts_per_vertex: float = Field(
        ge=0.0,
        description="SPTM keeps the top N = this x memory size smoothed scores as shortcuts (SPTM: 2000 of ~2500)",
    )
    min_gap: int = Field(ge=0, description="no shortcut between memory entries this close in time")
    window: int = Field(ge=0, description="median smoothing half-window of SPTM's shortcut scores (memory entries)")
    keep_fraction: float = Field(gt=0.0, le=1.0, description="Table 1's p_sparsify")


class MemoryParams(_Strict):
    """Map building (section 4.2) and the SPTM baseline."""

    min_gap: int = Field(ge=0, description="k: shortcuts only to vertices older than t - k")
    shortcut_thresholds: tuple[float, ...] = Field(min_length=1, description="Table 2's theta_shortcut values")
    sparsify_thresholds: tuple[float, ...] = Field(min_length=1, description="Table 1's theta_sparsify values")
    elimination: Literal["coverage", "literal"] = Field(
        description="vertex elimination: a neighbour stands in for the vertex (coverage) or section 4.2 read literally"
    )
    sptm: SPTMMemoryParams


class SPTMNavParams(_Strict):
    """SPTM's navigator (Savinov et al., 2018), with its published values."""

    waypoint_threshold: float = Field(gt=0.0, lt=1.0, description="s_reach: a waypoint must score this")
    local_threshold: float = Field(gt=0.0, lt=1.0, description="s_local: localization along the last path")
    horizon: int = Field(ge=1, description="waypoints up to this many path vertices ahead (SPTM: 7)")
    neighbours: int = Field(ge=1, description="global localization takes the median of this many best")


class LocalizationParams(_Strict):
    """Table 4: localization queries and what counts as correct."""

    samples: int = Field(ge=1, description="query locations per house and length")
    radius_m: float = Field(gt=0.0, description="a localization within this is correct")
    cross_check_tolerance_deg: float = Field(gt=0.0, description="R estimates must agree this well")
    cross_check_candidates: int = Field(ge=1, description="best-L vertices tried in turn")


class FixParams(_Strict):
    """C's visual fix (ours): while L says the next vertex is near, the learned C's hint is re-estimated from the
    two panoramas (its locator, the target's turned by R), as the local oracle C places a target it sees."""

    enabled: bool = Field(description="whether navigation and the sighted controllers use the fix")
    gate_m: float = Field(gt=0.0, description="with the oracle L: the gate is L's value at this distance")
    gate_l: float = Field(gt=0.0, lt=1.0, description="with the learned L: the gate, an L value")
    bearing: Literal["flow", "locator"] = Field(
        description="the target's bearing from the two panoramas' direction offsets (flow, ours; "
        "ptm/models/flow_bearing.py) or the locator's own placement (locator)"
    )
    flow_window_deg: float = Field(
        gt=0.0, lt=90.0, description="flow bearing: each direction is matched within this many degrees either way"
    )


class NavParams(_Strict):
    """Navigation episodes (sections 4.3 and 5.1)."""

    weight: Literal["euclidean", "neglog", "mix"] = Field(
        description="edge weight for planning: D, -log L, or D + mix x -log L (section 4.3 leaves the mix open)"
    )
    mix: float = Field(ge=0.0, description="the weight given to -log L in `mix`")
    fall_steps: int = Field(ge=1, description="re-localize after L falls for more than this many steps")
    step_budget: int = Field(ge=1, description="paper: 90 s; no step rate is given, so we budget steps")
    success_radius_m: float = Field(gt=0.0)
    goal_distance_m: tuple[float, float] = Field(description="geodesic start-goal range (paper: about 15 m)")

    @field_validator("goal_distance_m")
    @classmethod
    def _ordered_range(cls, value: tuple[float, float]) -> tuple[float, float]:
        if not 0.0 <= value[0] <= value[1]:
            raise InputError(f"expected [low, high] metres with 0 <= low <= high, got {list(value)}")
        return value

    episodes_per_house: int = Field(ge=1, description="navigation episodes per house (paper: 500 per test house)")
    sptm: SPTMNavParams
    localization: LocalizationParams
    fix: FixParams


class ParallelParams(_Strict):
    """Where the stages that fan out run; their outputs are the same bytes on either backend, so no stage
    depends on this section (and `section_hash` leaves it out)."""

    backend: Literal["local", "ray"] = Field(
        description="local: this machine's process pool; ray: tasks on a Ray cluster (pip install -e '.[ray]')"
    )
    ray_address: str = Field(
        min_length=1,
        description="ray: `local` starts Ray on this machine, `auto` joins the cluster this machine belongs to, "
        "or HOST:PORT of its head",
    )
    reuse: bool = Field(
        default=True,
        description="stages read what earlier stages computed (<data>/cache: learned L and R between exploration "
        "steps, navigation episodes); the same bytes either way",
    )
    lockstep: bool = Field(
        default=True,
        description="navigation steps the episodes of a sequence whose networks are all learned side by side, "
        "their networks' products batched (ptm.models.lockstep); the same rows either way",
    )
    env_workers: int = Field(
        default=1,
        ge=0,
        description="processes that step C's training environments, on either backend (1: in the training's own "
        "process; 0: one per core); the same bytes for any count",
    )


class Params(_Strict):
    """All parameters of one resolved profile."""

    profile: str
    seed: int = Field(ge=0)
    components: Literal["oracle", "learned"] = Field(description="what plays C, L and R in every experiment")
    world: WorldParams
    motion: MotionParams
    camera: CameraParams
    render: RenderParams
    explore: ExploreParams
    oracle: OracleParams
    networks: NetworkParams
    training: TrainingParams
    thresholds: ThresholdParams
    memory: MemoryParams
    nav: NavParams
    parallel: ParallelParams

    @model_validator(mode="after")
    def _steer_tolerance_reachable(self) -> Params:
        half_turn = self.motion.turn_deg / 2
        if self.oracle.c_steer_tolerance_deg < half_turn:
            raise ValueError(
                f"oracle.c_steer_tolerance_deg ({self.oracle.c_steer_tolerance_deg}) must be at least half of "
                f"motion.turn_deg ({half_turn}): no turn brings the path closer, so C would turn back and forth"
            )
        return self

    @model_validator(mode="after")
    def _flow_window_spans_a_bin(self) -> Params:
        if self.nav.fix.bearing == "flow" and self.flow_window_bins < 1:
            raise ValueError(
                f"nav.fix.flow_window_deg ({self.nav.fix.flow_window_deg}) is under half of one heading bin "
                f"({360.0 / self.networks.heading_bins:g} degrees at networks.heading_bins {self.networks.heading_bins}): "
                "the flow bearing would match every direction only with itself"
            )
        return self

    @property
    def flow_window_bins(self) -> int:
        """The flow bearing's window (`nav.fix.flow_window_deg`) in heading bins of the embedding cache."""
        return round(self.nav.fix.flow_window_deg * self.networks.heading_bins / 360.0)

    @property
    def fix_window_bins(self) -> int:
        """The visual fix's flow window in bins with `nav.fix.bearing: flow`, else 0 (the locator's own bearing)."""
        return self.flow_window_bins if self.nav.fix.bearing == "flow" else 0

    def section_hash(self, *names: str) -> str:
        """A short, stable hash of the named sections (all when none are named)."""
        data = self.model_dump(mode="json")
        chosen = {name: data[name] for name in (names or ("seed", "components") + SECTIONS)}
        return hashlib.sha256(json.dumps(chosen, sort_keys=True).encode()).hexdigest()[:16]


def value_at(params: Params, key: str) -> Any:
    """The value of a dotted key (`training.c.actor_critic.updates`)."""
    node: Any = params
    for part in key.split("."):
        node = getattr(node, part)
    return node


def updated(params: Params, changes: dict[str, Any]) -> Params:
    """`params` with each dotted key of `changes` set to its value, validated as a params file's values are."""
    data = params.model_dump()
    for key, value in changes.items():
        _apply_set(data, key.split("."), value, f"{key}={value!r}")
    try:
        return Params.model_validate(data)
    except ValidationError as exc:
        raise _format(exc, "updated params", {}, params.profile) from None


class UniqueKeyLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a mapping that names a key twice (the safe loader keeps the last silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        """The mapping, once every key is seen to be new."""
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} appears twice in one mapping", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep)


def dotted_leaves(data: dict[str, Any]) -> dict[str, Any]:
    """A nested mapping's values by dotted key, `section.key` (lists and other values are leaves)."""
    found: dict[str, Any] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict):
            for key, inner in value.items():
                walk(f"{prefix}.{key}" if prefix else str(key), inner)
        else:
            found[prefix] = value

    walk("", data)
    return found


def shadowed_edits(text: str, committed: str, profile: str, source: str) -> list[str]:
    """Base keys whose value `text` (a params file) changes from `committed` (the same file as committed) while
    `profile` sets that key, so the change does nothing: one line per key, naming both keys (`dvc exp run -S
    section.key=...` edits the base section)."""
    now, before = yaml.safe_load(text) or {}, yaml.safe_load(committed) or {}
    if not isinstance(now, dict) or not isinstance(before, dict):
        return []
    override = dotted_leaves((now.get("profiles") or {}).get(profile) or {})
    base = {key: value for key, value in now.items() if key not in ("profile", "profiles")}
    old = dotted_leaves({key: value for key, value in before.items() if key not in ("profile", "profiles")})
    lines = []
    for key, value in dotted_leaves(base).items():
        if key in override and key in old and old[key] != value:
            lines.append(
                f"{source}: {key} is {value!r} (committed: {old[key]!r}), but profile {profile} sets "
                f"profiles.{profile}.{key}: {override[key]!r}, which wins; change that key instead "
                f"(dvc exp run -S profiles.{profile}.{key}={value}), or commit the change if it is for other profiles"
            )
    return lines


def resolved_text(params: Params) -> str:
    """`params` as a params file of its one profile (sorted keys): `load_params` on it gives `params` back, and
    DVC reads each stage's sections from it, whichever profile chose them."""
    data = params.model_dump(mode="json")
    data["profiles"] = {params.profile: {}}
    return yaml.safe_dump(data, sort_keys=True)


def _deep_merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    merged = copy.deepcopy(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _deep_merge(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def _parse_set(item: str) -> tuple[list[str], Any]:
    if "=" not in item:
        raise ParamsError(f"--set {item!r}: expected key=value, e.g. render.workers=2")
    key, raw = item.split("=", 1)
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise ParamsError(f"--set {key}: value {raw!r} is not valid YAML: {exc}") from exc
    return key.strip().split("."), value


def _apply_set(data: dict[str, Any], path: list[str], value: Any, item: str) -> None:
    node = data
    for depth, key in enumerate(path[:-1]):
        if not isinstance(node.get(key), dict):
            raise ParamsError(f"--set {item}: unknown section {'.'.join(path[: depth + 1])!r}")
        node = node[key]
    if path[-1] not in node:
        known = ", ".join(sorted(node)) if isinstance(node, dict) else ""
        raise ParamsError(f"--set {item}: unknown key {'.'.join(path)!r} (known here: {known})")
    node[path[-1]] = value


def _origin(loc: tuple[Any, ...], override: dict[str, Any], profile: str) -> str:
    if not loc:  # a rule across sections: its message names the keys
        return f"profile {profile}"
    node: Any = override
    for key in loc:
        if not isinstance(node, dict) or key not in node:
            return ".".join(str(part) for part in loc)
        node = node[key]
    if node == {}:  # the profile names the section but sets nothing in it: the base section is at fault
        return ".".join(str(part) for part in loc)
    return f"profiles.{profile}." + ".".join(str(part) for part in loc)


def _format(exc: ValidationError, source: str, override: dict[str, Any], profile: str) -> ParamsError:
    lines = []
    for error in exc.errors():
        key = _origin(tuple(error["loc"]), override, profile)
        got = error.get("input")
        shown = "" if isinstance(got, dict) else f" (got {got!r})"
        message = error["msg"].removeprefix("Value error, ")
        lines.append(f"{source}: {key}: {message}{shown}")
    return ParamsError("\n".join(lines))


def load_params(
    path: str | Path = "params.yaml", profile: str | None = None, overrides: list[str] | tuple[str, ...] = ()
) -> Params:
    """Read `path`, apply the chosen profile (default: its top-level `profile`) and `--set` overrides."""
    path = Path(path)
    try:
        raw = yaml.load(path.read_text(), Loader=UniqueKeyLoader)
    except FileNotFoundError as exc:
        raise ParamsError(f"{path}: no such params file") from exc
    except yaml.YAMLError as exc:
        raise ParamsError(f"{path}: not valid YAML: {' '.join(str(exc).split())}") from exc
    if not isinstance(raw, dict):
        raise ParamsError(f"{path}: expected a mapping at the top level")
    allowed = {"profile", "seed", "components", "profiles", "parallel", *SECTIONS}
    for key in raw:
        if key not in allowed:
            raise ParamsError(f"{path}: {key}: unknown top-level key (expected one of {sorted(allowed)})")
    profiles = raw.get("profiles") or {}
    chosen = profile or raw.get("profile")
    if not isinstance(chosen, str):
        raise ParamsError(f"{path}: profile: expected the name of a profile, got {chosen!r}")
    if chosen not in profiles:
        raise ParamsError(f"{path}: profiles.{chosen}: no such profile (have {sorted(profiles)})")
    override = profiles[chosen] or {}
    if not isinstance(override, dict):
        raise ParamsError(f"{path}: profiles.{chosen}: expected a mapping of sections")
    base = {key: value for key, value in raw.items() if key != "profiles"}
    merged = _deep_merge(base, override)
    merged["profile"] = chosen
    for item in overrides:
        keys, value = _parse_set(item)
        if keys == ["profile"]:
            raise ParamsError(
                f"--set {item}: the profile is chosen by --profile (or the file's `profile`), not by --set: the "
                f"sections would keep profile {chosen}'s values"
            )
        _apply_set(merged, keys, value, item)
    try:
        return Params.model_validate(merged)
    except ValidationError as exc:
        raise _format(exc, str(path), override, chosen) from None
