# Table 1: navigation success against exploration length (paper section 5.1).
title: "Table 1: navigation success rate"
evaluator: navigation
paper: Table 1
key: length
headline: success_pct
summary: success
methods:
  - {id: sptm, label: SPTM, builder: sptm}
  - {id: sptm_sparse, label: "SPTM p_sparsify=0.2", builder: sptm, keep_fraction: 0.2}
  - {id: ptm_sparsify_06, label: "Ours theta_sparsify=0.6", builder: ptm, sparsify: 0.6}
  - {id: ptm_sparsify_08, label: "Ours theta_sparsify=0.8", builder: ptm, sparsify: 0.8}
  - {id: ptm_sparsify_09, label: "Ours theta_sparsify=0.9", builder: ptm, sparsify: 0.9}
