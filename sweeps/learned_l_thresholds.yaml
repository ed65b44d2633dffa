# The learned L's thresholds with the oracle C and R beside it: the ablation's "oracle C and R" row on the
# validation houses, over theta_shortcut, theta_sparsify and theta_reach, read on L calibrated as C's
# success probability (ptm/models/score_calibration.py). This study asks which values serve the learned
# L where C and R cannot fail it. On the Ls of two fresh pipelines (94ca80f, 0dc0613; tiny, 30 trials,
# 40 episodes) both studies put theta_shortcut at 0.91-0.94 among their best trials, theta_reach at
# 0.70-0.80 and 0.83-0.92; thresholds.learned in params.yaml rounds them (0.93 / 0.85 / 0.8).
experiment: ablation
method: ptm_oracle_cr
scenes: val
lengths: longest
search:
  shortcut: {low: 0.85, high: 0.995}
  sparsify: {low: 0.6, high: 0.99}
  reach: {low: 0.6, high: 0.99}
objectives:
  - {metric: success_pct, direction: maximize}
sampler: {name: tpe, seed: 0}
pruner: {name: none}
trials: 30
