# The learned L's thresholds with the oracle C and R beside it: the ablation's "oracle C and R" row on the
# validation houses, over theta_shortcut, theta_sparsify and theta_reach, read on L calibrated as C's
# success probability (ptm/models/score_calibration.py). This study asks which values serve the learned
# L where C and R cannot fail it. On the L that compares panoramas direction by direction, retrained on a
# fresh pipeline's labels (46d2c38 data; tiny, 30 trials, 40 episodes), the best trials put theta_shortcut
# at 0.97-0.99 and theta_reach at 0.93-0.98 (the best: 87.5 % at 0.991 / 0.741 / 0.981);
# thresholds.learned in params.yaml rounds them (0.99 / 0.8 / 0.95).
experiment: ablation
method: ptm_oracle_cr
scenes: val
lengths: longest
search:
  shortcut: {low: 0.9, high: 0.999}
  sparsify: {low: 0.6, high: 0.99}
  reach: {low: 0.8, high: 0.995}
objectives:
  - {metric: success_pct, direction: maximize}
sampler: {name: tpe, seed: 0}
pruner: {name: none}
trials: 30
