# Table 1's SPTM on the test houses with the SPTM sweep's best s_reach and s_local (found on the
# validation houses, sweeps/sptm.yaml), beside SPTM with its published values (0.95, 0.7), at the
# longest exploration length alone: the length the study chose its thresholds at.
title: "Table 1's SPTM with swept thresholds"
evaluator: navigation
paper: "Table 1 (SPTM row)"
key: length
headline: success_pct
summary: success
lengths: longest
thresholds_from: sweeps/sptm/best.yaml
methods:
  - {id: sptm_swept, label: "SPTM, swept thresholds", builder: sptm, swept: true}
  - {id: sptm, label: "SPTM, published thresholds", builder: sptm}
