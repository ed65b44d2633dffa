# The ptm pipeline. Each stage calls the `ptm` verb a person would type; `profile` in params.yaml picks
# the sizes (dvc exp run -S profile=micro runs everything small). The `params` stage writes the params as
# that profile resolves them (data/params.yaml), and every stage lists the sections it reads from there, so
# a change re-runs only the stages whose resolved values it changes (one of another profile re-runs none).
stages:
  params:
    cmd: ptm params --out data/params.yaml
    deps:
      - params.yaml
      - ptm/config.py
    outs:
      - data/params.yaml:
          cache: false

  envs:
    cmd: ptm envs
    deps:
      - ptm/sim/envs.py
      - ptm/sim/house.py
      - ptm/sim/layout.py
      - ptm/sim/occupancy.py
      - ptm/sim/scene.py
      - ptm/sim/textures.py
      - scenes
    params:
      - data/params.yaml:
          - profile
          - seed
          - world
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
      - data/params.yaml:
          - profile
          - camera
          - render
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
      - data/params.yaml:
          - profile
          - seed
          - world
          - motion
          - explore
    outs:
      - data/explore:
          persist: true  # resumable house by house
    metrics:
      - metrics/explore.json:
          cache: false

  truth:
    # geodesic and line-of-sight tables per house, computed once for every later stage (resumable)
    cmd: ptm truth
    deps:
      - data/envs
      - ptm/data/ground_truth.py
      - ptm/data/lattice.py
      - ptm/data/truth.py
      - ptm/sim/geodesic.py
      - ptm/sim/occupancy.py
    params:
      - data/params.yaml:
          - profile
          - render.lattice_spacing_m
    outs:
      - data/truth:
          persist: true  # a house whose tables are current is not rebuilt
    metrics:
      - metrics/truth.json:
          cache: false

  calibrate:
    cmd: ptm calibrate
    deps:
      - data/envs
      - data/explore
      - data/truth
      - ptm/data/ground_truth.py
      - ptm/data/track.py
      - ptm/experiments/calibrate.py
      - ptm/models/l_curve.py
      - ptm/models/oracles.py
      - ptm/sim/motion.py
    params:
      - data/params.yaml:
          - profile
          - seed
          - world
          - oracle
          - motion
          - explore
          - nav.success_radius_m
    outs:
      - data/calibration
    metrics:
      - metrics/calibrate.json:
          cache: false
    plots:
      - results/calibration.csv:
          cache: false
          x: geodesic_m
          y: steps
          template: scatter
      - results/calibration.png:
          cache: false

  train-encoder:
    cmd: ptm train encoder
    deps:
      - data/envs
      - data/truth
      - data/obs
      - data/calibration  # the reach task's labels (networks.encoder_reach_weight)
      - ptm/learn
      - ptm/models/networks.py
      - ptm/models/inputs.py  # what the networks are fed
      - ptm/models/l_curve.py
      - ptm/sim/occupancy.py  # the depth task's labels (networks.encoder_depth_weight)
    params:
      - data/params.yaml:
          - profile
          - seed
          - oracle
          - camera
          - networks
          - training
    outs:
      - data/models/encoder:
          persist: true  # resumes from last.ckpt
    metrics:
      - metrics/train-encoder.json:
          cache: false

  embeddings:
    cmd: ptm train embeddings
    deps:
      - data/obs
      - data/models/encoder
      - ptm/learn
      - ptm/models/networks.py
      - ptm/models/inputs.py  # what the networks are fed
    params:
      - data/params.yaml:
          - profile
          - seed
          - camera
          - networks
    outs:
      - data/embeddings:
          persist: true  # houses already cached with this encoder are kept
    metrics:
      - metrics/train-embeddings.json:
          cache: false

  train-c:
    cmd: ptm train c
    deps:
      - data/envs
      - data/truth
      - data/explore
      - data/embeddings
      - ptm/learn
      - ptm/models/networks.py
      - ptm/models/inputs.py  # what the networks are fed
      - ptm/models/oracles.py  # the teacher C imitates
      - ptm/data/track.py  # its tasks' start and target frames
      - ptm/data/expert.py
      - ptm/sim/geodesic.py
      - ptm/sim/motion.py
    params:
      - data/params.yaml:
          - profile
          - seed
          - oracle
          - world
          - explore.goal_tolerance_m
          - explore.lookahead_m
          - nav.success_radius_m
          - motion
          - camera
          - networks
          - training
    outs:
      - data/models/c:
          persist: true  # resumes from last.ckpt
      - data/models/c_imitation:
          persist: true  # resumes from last.ckpt and the rounds it kept
    metrics:
      - metrics/train-c.json:
          cache: false

  train-c_nohint:
    cmd: ptm train c_nohint
    deps:
      - data/envs
      - data/truth
      - data/explore
      - data/embeddings
      - ptm/learn
      - ptm/models/networks.py
      - ptm/models/inputs.py  # what the networks are fed
      - ptm/models/oracles.py  # the teacher C imitates
      - ptm/data/track.py  # its tasks' start and target frames
      - ptm/data/expert.py
      - ptm/sim/geodesic.py
      - ptm/sim/motion.py
    params:
      - data/params.yaml:
          - profile
          - seed
          - oracle
          - world
          - explore.goal_tolerance_m
          - explore.lookahead_m
          - nav.success_radius_m
          - motion
          - camera
          - networks
          - training
    outs:
      - data/models/c_nohint:
          persist: true  # resumes from last.ckpt
      - data/models/c_nohint_imitation:
          persist: true  # resumes from last.ckpt and the rounds it kept
    metrics:
      - metrics/train-c_nohint.json:
          cache: false

  train-l:
    cmd: ptm train l
    deps:
      - data/envs
      - data/truth
      - data/explore
      - data/obs  # the pixels it trains on and caches end to end (training.encoder: end_to_end)
      - data/embeddings
      - data/calibration
      - data/models/c
      - ptm/learn
      - ptm/data/track.py  # the pairs C is rolled out on
      - ptm/models/l_curve.py
      - ptm/models/networks.py
      - ptm/models/inputs.py  # what the networks are fed
      - ptm/models/learned.py  # the test-house quality in its metrics
      - ptm/models/platt.py  # L's Platt scaling on the validation house
      - ptm/sim/motion.py
    params:
      - data/params.yaml:
          - profile
          - seed
          - oracle
          - nav.success_radius_m
          - motion
          - camera
          - networks
          - training
    outs:
      - data/models/l:
          persist: true  # resumes from last.ckpt
    metrics:
      - metrics/train-l.json:
          cache: false

  train-r:
    cmd: ptm train r
    deps:
      - data/envs
      - data/truth
      - data/obs
      - data/embeddings
      - ptm/learn
      - ptm/models/networks.py
      - ptm/models/inputs.py  # what the networks are fed
      - ptm/models/learned.py  # the test-house quality in its metrics
    params:
      - data/params.yaml:
          - profile
          - seed
          - camera
          - networks
          - training
    outs:
      - data/models/r:
          persist: true  # resumes from last.ckpt
    metrics:
      - metrics/train-r.json:
          cache: false

  train-locator:
    cmd: ptm train locator
    deps:
      - data/truth
      - data/embeddings
      - ptm/learn
      - ptm/models/networks.py
      - ptm/models/inputs.py
    params:
      - data/params.yaml:
          - profile
          - seed
          - networks
          - training
    outs:
      - data/models/locator:
          persist: true  # resumes from last.ckpt
    metrics:
      - metrics/train-locator.json:
          cache: false

  train-sptm_retrieval:
    cmd: ptm train sptm_retrieval
    deps:
      - data/envs
      - data/truth
      - data/explore
      - data/obs  # the pixels its own encoder trains on and caches (networks.sptm.encoder: own)
      - data/embeddings
      - ptm/learn
      - ptm/models/networks.py
      - ptm/models/inputs.py  # what the networks are fed
    params:
      - data/params.yaml:
          - profile
          - seed
          - camera
          - networks
          - training
    outs:
      - data/models/sptm_retrieval:
          persist: true  # resumes from last.ckpt
    metrics:
      - metrics/train-sptm_retrieval.json:
          cache: false

  train-sptm_locomotion:
    cmd: ptm train sptm_locomotion
    deps:
      - data/envs
      - data/truth
      - data/explore
      - data/obs  # the pixels its own encoder trains on and caches (networks.sptm.encoder: own)
      - data/embeddings
      - ptm/learn
      - ptm/models/networks.py
      - ptm/models/inputs.py  # what the networks are fed
    params:
      - data/params.yaml:
          - profile
          - seed
          - camera
          - networks
          - training
    outs:
      - data/models/sptm_locomotion:
          persist: true  # resumes from last.ckpt
    metrics:
      - metrics/train-sptm_locomotion.json:
          cache: false

  evaluate:
    # one stage per experiments/<name>.yaml (tests check this list against the folder); each depends on
    # its own YAML, the evaluator it names and the shared evaluation code, not on the other experiments
    foreach:
      table1: {evaluator: navigation, x: length, y: success_pct}
      table2: {evaluator: connectivity, x: r_m, y: connected_pct}
      table3: {evaluator: navigation, x: length, y: relative_path_pct}
      table4: {evaluator: localization, x: length, y: accuracy_pct}
      table5: {evaluator: controller, x: distance_m, y: success_pct}
      c_vision: {evaluator: vision, x: distance_m, y: success_pct}
      figure4: {evaluator: maps, x: length, y: vertices}
      figure5: {evaluator: map_size, x: length, y: vertices_mean}
      mesh_navigation: {evaluator: navigation, x: length, y: success_pct}
      ablation: {evaluator: navigation, x: length, y: success_pct}
    do:
      cmd: ptm evaluate ${key} --quiet
      deps:
        - experiments/${key}.yaml
        - reports/paper.yaml
        - data/envs
        - data/obs
        - data/explore
        - data/truth
        - data/calibration
        - data/embeddings
        - data/models/c
        - data/models/c_nohint
        - data/models/l
        - data/models/r
        - data/models/locator
        - data/models/sptm_retrieval
        - data/models/sptm_locomotion
        - ptm/data/ground_truth.py
        - ptm/experiments/${item.evaluator}.py
        - ptm/experiments/common.py
        - ptm/experiments/context.py
        - ptm/experiments/factory.py
        - ptm/experiments/result_run.py
        - ptm/experiments/measures.py
        - ptm/experiments/paper.py
        - ptm/experiments/registry.py
        - ptm/experiments/result.py
        - ptm/experiments/spec.py
        - ptm/memory
        - ptm/models
        - ptm/nav
        - ptm/learn
        - ptm/tracking
        - ptm/viz
        - ptm/sim/motion.py
      params: &evaluation_params
        - data/params.yaml:
            - profile
            - seed
            - components
            - training.encoder
            - training.c.budget_steps
            - training.c.actions
            - training.l.calibration_pairs
            - training.table5_pairs_per_house
            - networks.c_directions
            - world
            - motion
            - camera.sptm_fov_deg
            - explore.lengths
            - explore.sequences_per_house
            - explore.explored_radius_m
            - explore.goal_tolerance_m
            - explore.lookahead_m
            - oracle
            - thresholds
            - memory
            - nav
      metrics:
        - metrics/${key}.json:
            cache: false
      plots:
        - results/${key}.csv:
            cache: false
            x: ${item.x}
            y: ${item.y}
            template: by_method  # .dvc/plots/by_method.json: one line per method

  evaluate_oracle:
    # Tables 1-5 again with every network handed to its oracle (components: oracle): the report prints each
    # beside the learned table, so a reader sees what PTM and SPTM reach in our world with perfect networks
    foreach: [table1, table2, table3, table4, table5]
    do:
      cmd: ptm evaluate ${item} --set components=oracle --outputs oracle --quiet
      deps:
        - experiments/${item}.yaml
        - reports/paper.yaml
        - data/envs
        - data/explore
        - data/truth
        - data/calibration
        - ptm/data/ground_truth.py
        - ptm/experiments
        - ptm/memory
        - ptm/models
        - ptm/nav
        - ptm/tracking
        - ptm/sim/motion.py
      params: *evaluation_params
      metrics:
        - oracle/metrics/${item}.json:
            cache: false

  sweep:
    # a small Optuna study on the validation houses (sweeps/pipeline.yaml); resumable from its sqlite file
    cmd: ptm sweep sweeps/pipeline.yaml --workers 2 --quiet  # the same trials as one worker (tests/test_sweep.py)
    deps:
      - sweeps/pipeline.yaml
      - experiments/table1.yaml
      - data/envs
      - data/obs
      - data/explore
      - data/truth
      - data/calibration
      - data/embeddings
      - data/models/c  # every network navigation loads (ptm.experiments.factory.NETWORKS)
      - data/models/c_nohint
      - data/models/l
      - data/models/r
      - data/models/locator
      - data/models/sptm_retrieval
      - data/models/sptm_locomotion
      - ptm/sweeps
      - ptm/experiments
      - ptm/memory
      - ptm/models
      - ptm/nav
      - ptm/learn
      - ptm/sim/motion.py
    params: *evaluation_params
    outs:
      - sweeps/pipeline/best.yaml:
          cache: false
      - sweeps/pipeline.db:
          cache: false
          persist: true  # a killed study resumes; a study's name carries its spec and params hash
    metrics:
      - metrics/sweep-pipeline.json:
          cache: false

  sweep_sptm:
    # SPTM's s_reach and s_local chosen on the validation houses as PTM's thresholds are (sweeps/sptm.yaml)
    cmd: ptm sweep sweeps/sptm.yaml --workers 2 --quiet
    deps:
      - sweeps/sptm.yaml
      - experiments/table1.yaml
      - data/envs
      - data/obs
      - data/explore
      - data/truth
      - data/calibration
      - data/embeddings
      - data/models/c  # every network navigation loads (ptm.experiments.factory.NETWORKS)
      - data/models/c_nohint
      - data/models/l
      - data/models/r
      - data/models/locator
      - data/models/sptm_retrieval
      - data/models/sptm_locomotion
      - ptm/sweeps
      - ptm/experiments
      - ptm/memory
      - ptm/models
      - ptm/nav
      - ptm/learn
      - ptm/sim/motion.py
    params: *evaluation_params
    outs:
      - sweeps/sptm/best.yaml:
          cache: false
      - sweeps/sptm.db:
          cache: false
          persist: true
    metrics:
      - metrics/sweep-sptm.json:
          cache: false

  evaluate_swept:
    # experiments that take a sweep's best thresholds (their own stage: they depend on that sweep's best.yaml)
    foreach:
      table1_swept: {evaluator: navigation, x: length, y: success_pct, sweep: pipeline}
      table1_sptm_swept: {evaluator: navigation, x: length, y: success_pct, sweep: sptm}
    do:
      cmd: ptm evaluate ${key} --quiet
      deps:
        - experiments/${key}.yaml
        - sweeps/${item.sweep}/best.yaml
        - reports/paper.yaml
        - data/envs
        - data/obs
        - data/explore
        - data/truth
        - data/calibration
        - data/embeddings
        - data/models/c
        - data/models/c_nohint
        - data/models/l
        - data/models/r
        - data/models/locator
        - data/models/sptm_retrieval
        - data/models/sptm_locomotion
        - ptm/experiments
        - ptm/memory
        - ptm/models
        - ptm/nav
        - ptm/learn
        - ptm/tracking
        - ptm/sim/motion.py
      params: *evaluation_params
      metrics:
        - metrics/${key}.json:
            cache: false
      plots:
        - results/${key}.csv:
            cache: false
            x: ${item.x}
            y: ${item.y}
            template: by_method  # .dvc/plots/by_method.json: one line per method

  report:
    cmd: ptm report --quiet
    deps:
      - reports/paper.yaml
      - docs/choices.md
      - ptm/report
      - metrics/table1.json
      - metrics/table2.json
      - metrics/table3.json
      - metrics/table4.json
      - metrics/table5.json
      - metrics/c_vision.json
      - metrics/figure4.json
      - metrics/figure5.json
      - metrics/mesh_navigation.json
      - metrics/ablation.json
      - metrics/table1_swept.json
      - metrics/table1_sptm_swept.json
      - metrics/sweep-pipeline.json
      - metrics/sweep-sptm.json
      - oracle/metrics/table1.json
      - oracle/metrics/table2.json
      - oracle/metrics/table3.json
      - oracle/metrics/table4.json
      - oracle/metrics/table5.json
    params:
      - data/params.yaml:
          - profile
    outs:
      - reports/report.md:
          cache: false
      - reports/report.html:
          cache: false
      - reports/report-figures:
          cache: false
    metrics:
      - metrics/report.json:
          cache: false
