# ptm parameters. `profile` picks the block of `profiles:` that overrides the base sections below;
# `dvc exp run -S profile=micro` runs the whole pipeline small. Every verb also takes --profile and
# --set section.key=value. Numbers from the paper are marked (paper); the rest are our choices.
profile: tiny
seed: 0
components: learned               # what plays C, L and R everywhere: learned networks, or `oracle` (upper bounds, tests)

world:
  train_houses: 4
  test_houses: 2
  validation_houses: 1            # the `val` split: threshold sweeps evaluate here, never on the test houses
  min_area_m2: 60.0
  max_area_m2: 90.0
  min_rooms: 4
  max_rooms: 6
  room_min_side_m: 2.4
  corridor_width_m: 1.3
  door_width_m: 1.0
  extra_door_prob: 0.35
  wall_height_m: 2.5
  wall_thickness_m: 0.1
  furniture_per_room: [1, 3]
  clutter_per_room: [1, 4]
  textures_per_split: 24
  grid_resolution_m: 0.05
  agent_radius_m: 0.2
  agent_height_m: 1.0
  inflation_radius_m: 0.3
  inflation_weight: 4.0
  meshes:                         # imported beside the generated houses, into a split of their own (scenes/)
    - {file: scenes/apartment/apartment.obj, name: apartment, up: y, split: mesh, floor_z: 0.0}

motion:
  forward_m: 0.25                 # (paper) forward 25 cm
  turn_deg: 15.0                  # (paper) left / right 15 degrees
  actuation_sigma_xy_m: 0.03      # (paper) "variance 0.03 m", read as a standard deviation
  actuation_sigma_theta_deg: 3.0  # (paper) "variance 3 degree", read as a standard deviation
  odometry_sigma_xy_m: 0.03
  odometry_sigma_theta_deg: 3.0
  collision_substep_m: 0.05
  contact: slide                  # our choice: a blocked sub-step keeps its free axis (stop: halt at contact)

camera:
  pano_height: 64                 # paper: 128 x 342; tiny keeps the 3:8 aspect at half size
  pano_width: 171
  render_views: 4
  view_size: 64                   # paper: 128 x 128
  view_fov_deg: 120.0             # (paper) four 120-degree views spaced by 90 degrees
  network_views: 4
  sptm_fov_deg: 90.0
  camera_height_m: 1.0
  near_m: 0.05
  far_m: 40.0
  renderer: tiny

render:
  lattice_spacing_m: 0.25
  chunk_size: 128
  workers: 2
  compress_level: 1

explore:
  sequences_per_house: 2
  sequence_length: 2000           # (paper) exploration lengths 500 / 1000 / 2000
  lengths: [500, 1000, 2000]
  explored_radius_m: 1.5
  trajectories_per_house: 60
  min_trajectory_distance_m: 4.0
  max_trajectory_steps: 400
  goal_tolerance_m: 0.25
  lookahead_m: 0.5

oracle:                           # each oracle is as limited as the network it stands for (ptm/models/oracles.py)
  l_curve: fitted                 # L follows the local oracle C's measured success (`ptm calibrate`); `params`: the curve below
  l_follows: driving_c            # beside a learned C (an ablation), L follows that C's own rollouts instead (ours)
  max_probability: 1.0            # params curve, used by benches and `l_curve: params` (and the fit's start):
  reach_m: 3.34                   #   L = p_max * sigmoid((reach - g) / width) * exp(-detour / detour_scale);
  width_m: 0.43                   #   these are `ptm calibrate`'s fit on tiny (1200 pairs, 2026-12-13),
  detour_scale_m: 1.30            #   p_max is held at 1 (C starting on its target has reached it)
  nohint_reach_m: 1.51            # L for C without the hint (SPTM's controller): tiny's fit likewise
  nohint_width_m: 0.104
  l_noise_std: 0.0
  r_noise_deg: 0.0
  r_overlap_m: 3.0                # R is exact for panoramas in line of sight within 3 m, random otherwise
  c_sense_m: 2.0                  # C knows the occupancy within 2 m of itself
  c_sight_m: 1.5                  # C sees its target (in line of sight) within 1.5 m; beyond it follows the hint
  c_steer_tolerance_deg: 15.0     # C goes forward while its path lies within 15 degrees, one turn (ours; the expert: half)
  calibration_pairs_per_house: 300
  calibration_budget_steps: 30    # (paper) Table 5: success within 0.5 m in 30 steps
  calibration_max_distance_m: 6.0
  calibration_max_gap_steps: 80

networks:                         # section 4.1; paper sizes on the `paper` profile
  embedding: 128                  # per view (paper: 1024)
  encoder_width: 16               # first of the five convolutions
  hidden: 256                     # the heads' fully connected width (the paper does not say)
  heading_bins: 64                # embedding cache: 5.6-degree view directions (heading error <= 2.8 deg)
  c_directions: 16                # C compares its panorama with the target's over 16 directions (our addition)
  c_raw_views: true               # C also takes the four network views of each as they are (the paper's input)
  c_depth_weight: 0.0             # C reads its directions' free distances, trained on ray casts beside imitation (0: off)
  l_directions: 16                # L compares panoramas direction by direction over 16 directions (our choice)
  r_rounds: 3                     # (paper) three rounds of 4-way narrowing
  r_matched_views: 4              # R matches 4 of the other panorama's views each round (paper: 1; docs/choices.md)
  r_pair_distance_m: 1.0          # R's pairs: "close by" (nearer than 1 m: parallax stays small)
  contrastive_weight: 1.0         # the encoder also learns to match R's views across a batch (InfoNCE)
  encoder_reach_weight: 0.0       # the encoder also learns L's pretraining curve on lattice pairs (0: off; our addition, docs/choices.md)
  encoder_depth_weight: 3.0       # the encoder also predicts each view's free distance (ray casts on the grid; ours)
  encoder_depth_bins: 8           # ... at 8 bearings across the view
  encoder_depth_max_m: 3.0        # ... capped at 3 m
  sptm:                           # SPTM's retrieval and locomotion networks
    horizon_steps: 20             # frames within 20 steps are "reachable" (retrieval positives)
    negative_gap_steps: 100       # negatives at least 5 x 20 steps apart
    action_horizon: 5             # locomotion learns the action towards a frame up to 5 steps ahead
    frames: every_run             # SPTM's networks learn from every exploration sequence and expert trajectory
    retrieval_top: siamese        # retrieval reads [a; b; a * b; |a - b|] of the frozen views (docs/choices.md)
    encoder: shared               # they read the shared frozen encoder (own: each trains its own, end to end)

training:
  encoder: frozen                 # frozen encoder + cached embeddings (CPU); end_to_end on GPU machines
  encoder_samples: 20000
  encoder_epochs: 5
  head_samples: 20000
  head_epochs: 6                  # at most: a head stops when its validation loss has not fallen for `patience`
  patience: 1                     #   epochs, keeping its best epoch (0: all epochs, the last kept)
  batch_size: 256
  learning_rate: 0.001
  c:                              # C, the local controller
    envs: 32                      # tasks side by side
    budget_steps: 30              # (paper) Table 5: 30 steps
    max_distance_m: 5.0
    actions: sample               # C acts by drawing from its softmax (seeded per episode); `argmax`: greedy
    imitation:                    # C first imitates the local oracle C (DAgger; our addition, docs/choices.md)
      rounds: 8
      steps: 16000                # teacher-labelled env steps per round
      epochs: 2                   # passes over every round's labels so far, per round (4 fit no better: docs/choices.md)
      mix: 0.5                    # round r: the teacher drives a step with probability 0.5 ** r
      validation_steps: 2000      # after each round C drives the validation house alone: its agreement with the teacher
    actor_critic:                 # after imitation (paper: actor-critic alone)
      updates: 900
      critic_warmup: 50           # the first 50 train the value alone (the last layer: C stays as imitated)
      validation_pairs: 400       # every 100 updates C drives 400 validation-house pairs alone; the update
      validation_every: 100       #   with the highest success is kept (ours; 0 pairs: the last update)
      grad_clip: 0.5
      success_bonus: 0.0          # reward: the reduction of the distance `reward` names, plus this on arrival
      step_cost: 0.0
      reward: euclidean           # progress rewarded: euclidean (the paper's) or geodesic (in sight: straight)
      collision_cost: 0.0         # reward taken off a step that meets an obstacle
      rollout_steps: 10
      hint_noise_deg: 0.0         # the tasks keep the odometry's hint as it is (no turn,
      hint_offset_m: 0.0          #   no offset)
      gamma: 0.95
      entropy: 0.01
  l:                              # L, the reachability network
    pretrain_samples: 200000      # our choice (the paper had 1M labelled pairs): L first learns the oracle L's curve on
                                  #   free lattice pairs, then C's own rollouts (data/calibration's fitted curve)
    target_headings: 0            # each label again this many times with the target turned at random (L's panorama
                                  #   descriptors barely change with the heading; 4 copies made it more sure of near pairs)
    far_fraction: 0.25            # "random sampling observations from space": a quarter of L's pairs anywhere in the house
    label_pairs: 20000            # C rollouts labelling L (raw-view L, test-house AUC 0.75 at 4000, 0.80 at 12000, 0.82 at 40000)
    calibration_pairs: 2000       # ours: C rollouts on the validation house that calibrate L as C's success probability
  locator:                        # C's visual fix (ours)
    pairs_per_house: 8000         # sighted pairs per training house
    epochs: 20
  table5_pairs_per_house: 400     # paper: 2,000 per test house
  accelerator: cpu
  devices: 1
  strategy: auto
  num_nodes: 1
  precision: 32-true
  threads: 0                      # torch threads of a training process (0: one per core, torch's default)

thresholds:                       # theta where a table does not vary it (the paper does not say), per component kind:
  oracle:                         #   as distances: theta = the fitted oracle L at that straight-line distance (its curve
    shortcut_m: 0.4               #   is flat near 1, so the values sit close to 1 and move with every refit;
    sparsify_m: 0.85              #   data/calibration/oracle_l.json has the curve)
    reach_m: 0.55
  learned:                        # the learned L, calibrated as C's success probability (docs/choices.md), chosen
    shortcut: 0.99                #   on the validation house by sweeps/learned_l_thresholds.yaml: its 30-trial study
    sparsify: 0.8                 #   on a fresh pipeline's L (46d2c38 data, L retrained at this commit) ranks
    reach: 0.95                   #   shortcut 0.97-0.99 and reach 0.93-0.98 best; sparsify matters less

memory:
  min_gap: 10
  shortcut_thresholds: [0.8, 0.9, 0.95]   # (paper) Table 2
  sparsify_thresholds: [0.6, 0.8, 0.9]    # (paper) Table 1
  elimination: coverage                   # a neighbour must stand in for a removed vertex; `literal`: section 4.2 as written
  sptm:                                   # SPTM's memory, as its code builds it
    subsampling: 4                        # MEMORY_SUBSAMPLING
    shortcuts_per_vertex: 0.8             # SPTM keeps its top 2000 shortcuts for memories of ~2500 frames
    min_gap: 5                            # MIN_SHORTCUT_DISTANCE (memory entries)
    window: 10                            # SHORTCUT_WINDOW (memory entries)
    keep_fraction: 0.2                    # (paper) Table 1's p_sparsify = 0.2: one in five of SPTM's memory kept

nav:
  weight: mix                     # D + mix * -log L: shortcuts store D = 0, so plain Euclidean planning
                                  #   rides long shortcuts blind (docs/choices.md)
  mix: 1.0
  fall_steps: 5                   # (paper) "continuously decreasing for more than 5 time steps"
  step_budget: 500                # (paper) 90 s; the paper gives no step rate
  success_radius_m: 0.5           # (paper)
  goal_distance_m: [4.0, 10.0]    # paper: about 15 m in 294 m^2 houses; tiny houses are smaller
  episodes_per_house: 20
  sptm:                           # SPTM's navigator
    waypoint_threshold: 0.95      # s_reach (INTERMEDIATE_REACHABLE_GOAL_THRESHOLD)
    local_threshold: 0.7          # s_local (WEAK_INTERMEDIATE_REACHABLE_GOAL_THRESHOLD)
    horizon: 7                    # MAX_LOOK_AHEAD
    neighbours: 5                 # NUMBER_OF_NEAREST_NEIGHBOURS
  localization:                   # Table 4
    samples: 200                  # paper: 500
    radius_m: 1.5                 # (paper)
    cross_check_tolerance_deg: 10.0
    cross_check_candidates: 5
  fix:                            # ours: near the next vertex, the learned C's hint is placed from the panoramas
    enabled: true
    gate_m: 1.5                   # gated by the oracle L's value at 1.5 m (oracle.c_sight_m)
    gate_l: 0.2                   # ... or by the calibrated learned L above 0.2 (the raw 0.1 chosen on the validation
                                  #   house, through both calibrations above; docs/choices.md)
    bearing: flow                 # the bearing from how the two panoramas' directions are displaced
    flow_window_deg: 22.5         # each direction matched within 22.5 degrees either way (docs/choices.md)

parallel:                         # where the stages that fan out run (the same bytes either way; no stage depends on it)
  backend: local                  # this machine's process pool; `ray`: a Ray cluster's tasks (docs/cluster.md)
  ray_address: local              # ray: `local` starts Ray here, `auto` joins this machine's cluster, or HOST:PORT
  reuse: true                     # stages read what earlier ones computed (data/cache: learned L and R between
                                  #   exploration steps, navigation episodes)
  lockstep: true                  # the episodes of learned networks step side by side, their products batched
  env_workers: 1                  # processes stepping C's training environments (1: the training's own;
                                  #   0: one per core; no faster on 2 cores, docs/choices.md)

profiles:
  micro:
    world: {train_houses: 1, test_houses: 1, min_area_m2: 24.0, max_area_m2: 30.0, min_rooms: 2, max_rooms: 3,
            furniture_per_room: [1, 1], clutter_per_room: [0, 1], textures_per_split: 6}
    motion: {}
    camera: {pano_height: 32, pano_width: 84, view_size: 32}
    render: {lattice_spacing_m: 0.5, chunk_size: 32}
    explore: {sequences_per_house: 1, sequence_length: 300, lengths: [100, 200, 300], trajectories_per_house: 4,
              min_trajectory_distance_m: 2.5, max_trajectory_steps: 150}
    oracle: {calibration_pairs_per_house: 120, l_curve: params}  # 120 pairs fit a noisy tail: evaluate on tiny's fit
    networks: {embedding: 32, encoder_width: 8, hidden: 64, heading_bins: 16, c_directions: 8, r_rounds: 2}
    training: {encoder_samples: 800, encoder_epochs: 2, head_samples: 1000, head_epochs: 2, batch_size: 64,
               table5_pairs_per_house: 40,
               c: {envs: 8, imitation: {rounds: 3, steps: 1000, validation_steps: 200},
                   actor_critic: {updates: 20, critic_warmup: 5, validation_pairs: 40, validation_every: 10}},
               l: {label_pairs: 200, calibration_pairs: 200, pretrain_samples: 2000},
               locator: {pairs_per_house: 500, epochs: 3}}
    thresholds: {}
    memory: {}
    nav: {goal_distance_m: [2.5, 6.0], episodes_per_house: 6, step_budget: 300, localization: {samples: 40}}
  tiny:
    world: {}
    motion: {}
    camera: {}
    render: {}
    explore: {}
    oracle: {}
    networks: {}
    training: {}
    thresholds: {}
    memory: {}
    nav: {}
  paper:
    world: {train_houses: 20, test_houses: 5, min_area_m2: 220.0, max_area_m2: 370.0, min_rooms: 8, max_rooms: 14,
            furniture_per_room: [2, 4], clutter_per_room: [2, 6], textures_per_split: 64}
    motion: {}
    camera: {pano_height: 128, pano_width: 342, view_size: 128}
    render: {lattice_spacing_m: 0.125, chunk_size: 512, workers: 8}  # views read within 9 cm of the agent: at tiny's
                                  #   0.25 m the lattice caps even the full-map expert at 3 m (docs/choices.md)
    explore: {sequences_per_house: 100, trajectories_per_house: 2500, min_trajectory_distance_m: 8.0,
              max_trajectory_steps: 900}
    oracle: {}
    networks: {embedding: 1024, encoder_width: 32, hidden: 512}
    training: {encoder: end_to_end, encoder_samples: 500000, encoder_epochs: 10, head_samples: 1000000, head_epochs: 10,
               table5_pairs_per_house: 2000, accelerator: auto, devices: auto,
               c: {envs: 128, imitation: {steps: 200000}, actor_critic: {updates: 20000, validation_every: 1000}},
               l: {label_pairs: 200000, calibration_pairs: 20000}}
    thresholds: {}
    memory: {}
    nav: {goal_distance_m: [13.0, 17.0], episodes_per_house: 500, step_budget: 900, localization: {samples: 500}}
