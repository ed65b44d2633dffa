# The learned L's thresholds with the oracle C and R beside it: the ablation's "oracle C and R" row on the
# validation houses, over theta_shortcut, theta_sparsify and theta_reach. The learned L saturates near 1
# within about half a metre, so the paper's 0.95 / 0.9 admit pairs too far apart for a shortcut (stored
# with D = 0) or an arrival; this study asks which values serve the learned L where C and R cannot fail
# it. At f0bb611 (tiny, 30 trials) its best was 0.9876 / 0.8242 / 0.9556 (47.5 % on the validation house):
# thresholds.learned in params.yaml.
experiment: ablation
method: ptm_oracle_cr
scenes: val
lengths: longest
search:
  shortcut: {low: 0.9, high: 0.9995}
  sparsify: {low: 0.8, high: 0.999}
  reach: {low: 0.8, high: 0.999}
objectives:
  - {metric: success_pct, direction: maximize}
sampler: {name: tpe, seed: 0}
pruner: {name: none}
trials: 30
