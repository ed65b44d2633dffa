# Table 3: length of the executed path relative to SPTM's, on episodes both succeed in (section 5.2).
# A length where fewer than min_units episodes succeed for both methods reads "not measured" in the report;
# beside it, each method's path against the shortest path over its own successes, and its SPL.
title: "Table 3: length of executed path compared to the baseline"
evaluator: navigation
paper: Table 3
key: length
headline: relative_path_pct
higher_is_better: false
summary: relative_path
reference: sptm
min_units: 30
methods:
  - {id: sptm, label: SPTM, builder: sptm}
  - {id: ptm_shortcut_09, label: "Ours theta_shortcut=0.9", builder: ptm, shortcut: 0.9}
