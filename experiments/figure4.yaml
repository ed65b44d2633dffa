# Figure 4: the maps PTM and SPTM build from one exploration sequence, drawn over the floor plan.
title: "Figure 4: PTM's map beside SPTM's"
evaluator: maps
paper: Figure 4
key: length
headline: vertices
higher_is_better: false
methods:
  - {id: ptm, label: Ours, builder: ptm}
  - {id: sptm, label: SPTM, builder: sptm}
