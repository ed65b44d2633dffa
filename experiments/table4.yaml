# Table 4: localization accuracy (the chosen vertex within 1.5 m), plain and with R's cross-checks (section 5.4).
title: "Table 4: localization accuracy"
evaluator: localization
paper: Table 4
key: length
headline: accuracy_pct
methods:
  - {id: sptm, label: SPTM, builder: sptm}
  - {id: ptm, label: Ours, builder: ptm}
  - {id: ptm_cross_2, label: "Ours 2-way crs-vali", builder: ptm, ways: 2}
  - {id: ptm_cross_4, label: "Ours 4-way crs-vali", builder: ptm, ways: 4}
