# Table 1's PTM on the test houses with the pipeline sweep's best thresholds (found on the validation
# houses), beside the paper's row (theta_sparsify 0.9; theta_shortcut and theta_reach as params set them),
# at the longest exploration length alone: the length the study chose its thresholds at.
title: "Table 1 with swept thresholds"
evaluator: navigation
paper: "Table 1 (theta_sparsify = 0.9 row)"
key: length
headline: success_pct
summary: success
lengths: longest
thresholds_from: sweeps/pipeline/best.yaml
methods:
  - {id: ptm_swept, label: "Ours, swept thresholds", builder: ptm, swept: true}
  - {id: ptm_sparsify_09, label: "Ours theta_sparsify=0.9", builder: ptm, sparsify: 0.9}
