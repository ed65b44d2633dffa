# Figure 5: vertices in memory as exploration grows (section 5.3), with the share of explored space covered.
title: "Figure 5: map size against exploration length"
evaluator: map_size
paper: Figure 5
key: length
headline: vertices_mean
higher_is_better: false
marks: 20
methods:
  - {id: ptm, label: Ours, builder: ptm}
  - {id: sptm, label: SPTM, builder: sptm}
  - {id: sptm_sparse, label: "SPTM p_sparsify=0.2", builder: sptm, keep_fraction: 0.2}
