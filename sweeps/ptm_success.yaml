# One objective: Table 1's PTM (theta_sparsify 0.9 row) navigation success on the validation houses,
# over theta_shortcut, theta_sparsify and theta_reach.
experiment: table1
method: ptm_sparsify_09
scenes: val
search:
  shortcut: {low: 0.5, high: 0.999}
  sparsify: {low: 0.5, high: 0.999}
  reach: {low: 0.5, high: 0.999}
objectives:
  - {metric: success_pct, direction: maximize}
sampler: {name: tpe, seed: 0}
pruner: {name: median}
trials: 12
