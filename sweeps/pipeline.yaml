# The pipeline's small study (DVC stage `sweep`, default profile): Table 1's PTM on the validation
# houses at the longest exploration length, four trials over the three thresholds and the visual fix's
# gate (theta_fix, an L value: nav.fix.gate_l), two objectives (success up, map size down), so
# the report shows a Pareto front of success against vertices; best.yaml holds the Pareto trial with the
# highest success, which experiments/table1_swept.yaml takes to the test houses beside the paper's thresholds.
experiment: table1
method: ptm_sparsify_09
scenes: val
lengths: longest
search:
  shortcut: {low: 0.9, high: 0.999}
  sparsify: {low: 0.6, high: 0.99}
  reach: {low: 0.8, high: 0.995}
  fix: {low: 0.02, high: 0.9, log: true}
objectives:
  - {metric: success_pct, direction: maximize}
  - {metric: vertices, direction: minimize}
sampler: {name: nsga2, seed: 0}
pruner: {name: none}
trials: 4
