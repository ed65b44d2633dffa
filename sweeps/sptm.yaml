# SPTM's thresholds chosen as PTM's are (DVC stage sweep_sptm): Table 1's SPTM on the validation houses at
# the longest exploration length, four trials over s_reach (`reach`: the score a waypoint, and a global
# localization, must reach; SPTM's published 0.95) and s_local (`local`: localization along the last
# path; 0.7). experiments/table1_sptm_swept.yaml takes the best trial to the test houses beside the
# published values. SPTM's memory does not depend on them, so success is the one objective.
experiment: table1
method: sptm
scenes: val
lengths: longest
search:
  reach: {low: 0.5, high: 0.99}
  local: {low: 0.2, high: 0.95}
objectives:
  - {metric: success_pct, direction: maximize}
sampler: {name: tpe, seed: 0}
pruner: {name: none}
trials: 4
