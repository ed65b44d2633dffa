# The ptm pipeline. Each stage calls the `ptm` verb a person would type; `profile` in params.yaml picks
# the sizes (dvc exp run -S profile=micro runs everything small). Every stage lists the params it reads,
# for every profile, so a change re-runs only what it touches.
stages:
  envs:
    cmd: ptm envs
    deps:
      - ptm/sim/envs.py
      - ptm/sim/house.py
      - ptm/sim/layout.py
      - ptm/sim/occupancy.py
      - ptm/sim/scene.py
      - ptm/sim/textures.py
    params:
      - profile
      - seed
      - world
      - profiles.micro.world
      - profiles.tiny.world
      - profiles.paper.world
    outs:
      - data/envs
    metrics:
      - metrics/envs.json:
          cache: false

  render:
    cmd: ptm render
    deps:
      - data/envs
      - ptm/sim/camera.py
      - ptm/sim/scene.py
      - ptm/data/lattice.py
      - ptm/data/obs_store.py
      - ptm/data/render.py
    params:
      - profile
      - camera
      - render
      - profiles.micro.camera
      - profiles.tiny.camera
      - profiles.paper.camera
      - profiles.micro.render
      - profiles.tiny.render
      - profiles.paper.render
    outs:
      - data/obs:
          persist: true  # resumable: finished chunks are kept and checked, not re-rendered
    metrics:
      - metrics/render.json:
          cache: false

  explore:
    cmd: ptm explore
    deps:
      - data/envs
      - ptm/data/expert.py
      - ptm/data/explore.py
      - ptm/sim/geodesic.py
      - ptm/sim/motion.py
    params:
      - profile
      - seed
      - world
      - motion
      - explore
      - profiles.micro.world
      - profiles.tiny.world
      - profiles.paper.world
      - profiles.micro.motion
      - profiles.tiny.motion
      - profiles.paper.motion
      - profiles.micro.explore
      - profiles.tiny.explore
      - profiles.paper.explore
    outs:
      - data/explore:
          persist: true  # resumable house by house
    metrics:
      - metrics/explore.json:
          cache: false

  calibrate:
    cmd: ptm calibrate
    deps:
      - data/envs
      - data/explore
      - ptm/data/ground_truth.py
      - ptm/models/calibration.py
      - ptm/models/oracles.py
    params:
      - profile
      - seed
      - world
      - oracle
      - motion
      - explore
      - nav.success_radius_m
      - profiles.micro.world
      - profiles.tiny.world
      - profiles.paper.world
      - profiles.micro.explore
      - profiles.tiny.explore
      - profiles.paper.explore
      - profiles.micro.oracle
      - profiles.tiny.oracle
      - profiles.paper.oracle
      - profiles.micro.motion
      - profiles.tiny.motion
      - profiles.paper.motion
    outs:
      - data/calibration
    metrics:
      - metrics/calibrate.json:
          cache: false
    plots:
      - results/calibration.csv:
          cache: false

  evaluate:
    foreach: [table1, table2, table3, table4, figure5]
    do:
      cmd: ptm evaluate ${item}
      deps:
        - data/envs
        - data/explore
        - data/calibration
        - ptm/data/ground_truth.py
        - ptm/experiments
        - ptm/memory
        - ptm/models
        - ptm/nav
      params:
        - profile
        - seed
        - world
        - motion
        - camera.sptm_fov_deg
        - explore.lengths
        - explore.sequences_per_house
        - explore.explored_radius_m
        - explore.goal_tolerance_m
        - explore.lookahead_m
        - oracle
        - memory
        - nav
        - profiles.micro.world
        - profiles.tiny.world
        - profiles.paper.world
        - profiles.micro.motion
        - profiles.tiny.motion
        - profiles.paper.motion
        - profiles.micro.camera
        - profiles.tiny.camera
        - profiles.paper.camera
        - profiles.micro.explore
        - profiles.tiny.explore
        - profiles.paper.explore
        - profiles.micro.oracle
        - profiles.tiny.oracle
        - profiles.paper.oracle
        - profiles.micro.memory
        - profiles.tiny.memory
        - profiles.paper.memory
        - profiles.micro.nav
        - profiles.tiny.nav
        - profiles.paper.nav
      metrics:
        - metrics/${item}.json:
            cache: false
      plots:
        - results/${item}.csv:
            cache: false
