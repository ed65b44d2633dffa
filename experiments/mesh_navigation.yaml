# Navigation in an imported mesh (scenes/apartment, a y-up OBJ), beside the generated test houses: the
# same episodes for PTM and SPTM at every exploration length, in a house the generator did not make.
title: "Navigation in an imported mesh (scenes/apartment)"
evaluator: navigation
paper: "Table 1's setting, in an imported mesh"
key: length
headline: success_pct
summary: success
scenes: mesh
methods:
  - {id: sptm, label: SPTM, builder: sptm}
  - {id: ptm, label: Ours, builder: ptm}
