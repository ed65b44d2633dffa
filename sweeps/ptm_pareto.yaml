# Two objectives: success up, map size down (a Pareto front of success against vertices).
experiment: table1
method: ptm_sparsify_09
scenes: val
search:
  shortcut: {low: 0.5, high: 0.999}
  sparsify: {low: 0.5, high: 0.999}
objectives:
  - {metric: success_pct, direction: maximize}
  - {metric: vertices, direction: minimize}
sampler: {name: nsga2, seed: 0}
pruner: {name: none}
trials: 12
