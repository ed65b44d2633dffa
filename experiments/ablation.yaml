# Which learned network costs PTM its success: Table 1's theta_sparsify 0.9 row at the longest exploration
# length, with each subset of C, L and R handed to its oracle (learned runs; the rest stay learned).
# A handed-over L takes the oracle's thresholds (thresholds.oracle) where the method leaves them out, and
# it follows the measured success of the C that drives: fitted to the learned C's own rollouts while the
# learned C drives (oracle.l_follows), to the local oracle C's with C handed over too. With all three
# handed over, the row is the oracle run's Table 1 row. The last row drives the local oracle C on the
# learned C's oracle L and R (`l_of_learned_c`), the map of "oracle L and R": only C differs between them.
# SPTM's rows do the same for the baseline: its retrieval network (its L) and its locomotion network (its C)
# handed to SPTM's oracles (the narrow-view L and the local oracle C that must face its target), one at a
# time and both; with both handed over the row is the oracle run's Table 1 SPTM row. The swapped rows keep
# every network and map but show the navigator a random place's panorama at each vertex: the success they
# lose is what the map's pictures are worth to each method.
title: "Ablation: learned PTM and SPTM with networks handed to their oracles"
evaluator: navigation
paper: "none (ours): Table 1's theta_sparsify = 0.9 row, components swapped one by one"
key: length
headline: success_pct
summary: success
lengths: longest
methods:
  - {id: ptm, label: "Ours, learned C, L, R", builder: ptm, sparsify: 0.9}
  - {id: ptm_oracle_c, label: "Ours, oracle C", builder: ptm, sparsify: 0.9, oracles: [c]}
  - {id: ptm_oracle_l, label: "Ours, oracle L", builder: ptm, sparsify: 0.9, oracles: [l]}
  - {id: ptm_oracle_r, label: "Ours, oracle R", builder: ptm, sparsify: 0.9, oracles: [r]}
  - {id: ptm_oracle_cl, label: "Ours, oracle C and L", builder: ptm, sparsify: 0.9, oracles: [c, l]}
  - {id: ptm_oracle_lr, label: "Ours, oracle L and R", builder: ptm, sparsify: 0.9, oracles: [l, r]}
  - {id: ptm_oracle_cr, label: "Ours, oracle C and R", builder: ptm, sparsify: 0.9, oracles: [c, r]}
  - {id: ptm_oracle_clr, label: "Ours, oracle C, L and R", builder: ptm, sparsify: 0.9, oracles: [c, l, r]}
  - {id: ptm_oracle_clr_learned_l, label: "Ours, oracle C, L and R, L of the learned C", builder: ptm, sparsify: 0.9,
     oracles: [c, l, r], l_of_learned_c: true}
  - {id: sptm, label: "SPTM, learned retrieval and locomotion", builder: sptm}
  - {id: sptm_oracle_l, label: "SPTM, oracle retrieval", builder: sptm, oracles: [l]}
  - {id: sptm_oracle_c, label: "SPTM, oracle locomotion", builder: sptm, oracles: [c]}
  - {id: sptm_oracle_cl, label: "SPTM, oracle retrieval and locomotion", builder: sptm, oracles: [c, l]}
  - {id: ptm_swapped_panoramas, label: "Ours, learned, each vertex showing a random place", builder: ptm,
     sparsify: 0.9, swapped_panoramas: true}
  - {id: sptm_swapped_panoramas, label: "SPTM, learned, each vertex showing a random place", builder: sptm,
     swapped_panoramas: true}
