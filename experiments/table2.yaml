# Table 2: connectivity of observations close in space (paper section 5.2). PTM is measured on its
# unsparsified map: the graph whose shortcuts theta_shortcut decides.
title: "Table 2: learned map connectivity"
evaluator: connectivity
paper: Table 2
key: r_m
headline: connected_pct
radii_m: [0.2, 0.5, 1.0]
methods:
  - {id: sptm, label: SPTM, builder: sptm}
  - {id: ptm_shortcut_08, label: "Ours theta_shortcut=0.8", builder: ptm, shortcut: 0.8, unsparsified: true}
  - {id: ptm_shortcut_09, label: "Ours theta_shortcut=0.9", builder: ptm, shortcut: 0.9, unsparsified: true}
  - {id: ptm_shortcut_095, label: "Ours theta_shortcut=0.95", builder: ptm, shortcut: 0.95, unsparsified: true}
