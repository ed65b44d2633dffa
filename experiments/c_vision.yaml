# Does C use its images? (not in the paper; issue: a controller that uses its eyes) The trained C beside
# copies of it with one input replaced, SPTM's locomotion network likewise, and baselines, all on the same
# test-house pairs as Table 5 (ptm/experiments/control_probes.py). A C that scores as well with a random target or a
# frozen view as with its own has not learned from that input. The hinted C's random-target and frozen-view
# rows are retired: with an exact hint over these pairs a hint follower loses little to either, so they
# showed nothing (`ptm diagnose vision` still runs them). The controllers without a hint keep theirs, and
# the ablation's swapped-panorama rows show what the map's pictures are worth to navigation.
title: "C's inputs probed: success with a random target, a frozen view, and baselines"
evaluator: vision
paper: "none (our diagnostic)"
key: distance_m
headline: success_pct
distances_m: [0.5, 1.0, 3.0, 5.0]
tolerance_m: 0.2
methods:
  - {id: c, label: "C", builder: c}
  - {id: nohint_c, label: "C w/o delta p", builder: c, hint: false}
  - {id: nohint_c_random_target, label: "C w/o delta p, random target", builder: c, hint: false}
  - {id: nohint_c_frozen_view, label: "C w/o delta p, first view kept", builder: c, hint: false}
  - {id: sptm_c, label: "SPTM's locomotion", builder: c, hint: false}
  - {id: sptm_c_random_target, label: "SPTM's locomotion, random target", builder: c, hint: false}
  - {id: sptm_c_frozen_view, label: "SPTM's locomotion, first view kept", builder: c, hint: false}
  - {id: sighted_c, label: "C w/o delta p, target placed by the visual fix", builder: c, hint: false}
  - {id: sighted_c_random_target, label: "C w/o delta p with the fix, random target", builder: c, hint: false}
  - {id: sighted_c_frozen_view, label: "C w/o delta p with the fix, first view kept", builder: c, hint: false}
  - {id: blind, label: "blind hint follower (no images)", builder: c}
  - {id: teacher, label: "local oracle C (C's teacher)", builder: c}
  - {id: expert, label: "full-map expert", builder: c}
  - {id: teacher_at_node, label: "local oracle C, acting from the lattice node C's views are read at", builder: c}
  - {id: expert_at_node, label: "full-map expert, acting from the lattice node C's views are read at", builder: c}
  - {id: random, label: "random actions", builder: c}
