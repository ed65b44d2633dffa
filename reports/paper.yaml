# The paper's numbers, transcribed once, keyed by experiment, method id and setting (the experiment's
# `key`: exploration length, r in metres, goal distance in metres). A row whose setting is not here
# (micro's lengths 100 / 200 / 300, say) shows no paper number.
experiments:
  table1:
    source: "Table 1: navigation success rate (%), exploration lengths 500 / 1000 / 2000"
    values:
      sptm: {500: 49.7, 1000: 64.8, 2000: 69.2}
      sptm_sparse: {500: 3.8, 1000: 12.3, 2000: 15.4}
      ptm_sparsify_06: {500: 64.9, 1000: 79.1, 2000: 82.3}
      ptm_sparsify_08: {500: 81.8, 1000: 89.0, 2000: 91.2}
      ptm_sparsify_09: {500: 82.5, 1000: 92.4, 2000: 93.9}
  table1_swept:
    source: "Table 1: navigation success rate (%), the theta_sparsify = 0.9 row"
    same_as: table1
  table1_sptm_swept:
    source: "Table 1: navigation success rate (%), the SPTM row"
    same_as: table1
  table2:
    source: "Table 2: learned map connectivity (%), r = 0.2 / 0.5 / 1.0 m, exploration length 2000"
    values:
      sptm: {0.2: 32.3, 0.5: 21.0, 1.0: 3.5}
      ptm_shortcut_08: {0.2: 97.5, 0.5: 89.0, 1.0: 78.3}
      ptm_shortcut_09: {0.2: 96.8, 0.5: 87.5, 1.0: 64.2}
      ptm_shortcut_095: {0.2: 96.3, 0.5: 81.5, 1.0: 42.0}
  table3:
    source: "Table 3: length of executed path relative to SPTM (%), exploration lengths 500 / 1000 / 2000"
    values:
      sptm: {500: 100.0, 1000: 100.0, 2000: 100.0}
      ptm_shortcut_09: {500: 73.7, 1000: 84.6, 2000: 91.0}
  table4:
    source: "Table 4: localization accuracy (%), exploration lengths 500 / 1000 / 2000"
    values:
      sptm: {500: 91.0, 1000: 84.2, 2000: 85.3}
      ptm: {500: 95.2, 1000: 96.2, 2000: 95.8}
      ptm_cross_2: {500: 98.2, 1000: 98.1, 2000: 97.3}
      ptm_cross_4: {500: 98.9, 1000: 98.2, 2000: 98.5}
  table5:
    source: "Table 5: local controller success rate (%), goal distance 0.5 / 1.0 / 3.0 / 5.0 m (+-0.2)"
    values:
      c: {0.5: 97.9, 1.0: 95.2, 3.0: 82.8, 5.0: 44.9}
      c_no_hint: {0.5: 98.0, 1.0: 93.5, 3.0: 42.0, 5.0: 23.1}

# The paper's qualitative claims. `better` holds when the 95% bootstrap interval of
# (first - second) lies wholly on the experiment's better side at every listed setting (all: every
# setting measured); `slower_growth` compares vertex growth from half to full exploration length, and with
# `max_growth` the first method's growth interval must also end below it: "converges" is read as the second
# half of the exploration adding at most half as many vertices as the first (x1.5; SPTM's memory grows x2).
claims:
  - {id: ptm_above_sptm, text: "PTM navigates more successfully than SPTM at every exploration length",
     experiment: table1, kind: better, first: ptm_sparsify_09, second: sptm}
  - {id: sparsified_sptm_collapses, text: "SPTM's success drops when its memory is sparsified uniformly",
     experiment: table1, kind: better, first: sptm, second: sptm_sparse}
  - {id: success_rises_with_sparsify, text: "PTM's success rises with theta_sparsify (0.9 above 0.6)",
     experiment: table1, kind: better, first: ptm_sparsify_09, second: ptm_sparsify_06}
  - {id: ptm_more_connected, text: "PTM's map connects close observations more often than SPTM's",
     experiment: table2, kind: better, first: ptm_shortcut_09, second: sptm}
  - {id: connectivity_falls_with_shortcut, text: "connectivity at r = 1 m falls as theta_shortcut rises (0.8 above 0.95)",
     experiment: table2, kind: better, first: ptm_shortcut_08, second: ptm_shortcut_095, at: [1.0]}
  - {id: shorter_paths, text: "PTM's executed paths are shorter than SPTM's",
     experiment: table3, kind: better, first: ptm_shortcut_09, second: sptm}
  - {id: better_localization, text: "PTM localizes more accurately than SPTM",
     experiment: table4, kind: better, first: ptm, second: sptm}
  - {id: cross_checks_help, text: "R's 4-way cross-check improves PTM's localization",
     experiment: table4, kind: better, first: ptm_cross_4, second: ptm}
  - {id: delta_p_helps_far, text: "the pose hint delta p helps C at 3 and 5 m",
     experiment: table5, kind: better, first: c, second: c_no_hint, at: [3.0, 5.0]}
  - {id: ptm_map_converges, text: "PTM's map size converges while SPTM's keeps growing",
     experiment: figure5, kind: slower_growth, first: ptm, second: sptm, max_growth: 1.5}
