# Table 5: the local controller with and without the pose hint delta p (section 5.5).
title: "Table 5: local controller success rate ablation"
evaluator: controller
paper: Table 5
key: distance_m
headline: success_pct
distances_m: [0.5, 1.0, 3.0, 5.0]
tolerance_m: 0.2
methods:
  - {id: c, label: C, builder: c, hint: true}
  - {id: c_no_hint, label: "C w/o delta p", builder: c, hint: false}
  # ours, not in the paper: no delta p, but each step C's visual fix places a target it sees from the two
  # panoramas and the hinted C drives on that (C w/o delta p while it sees none): navigation's last-leg rule
  - {id: c_no_hint_fix, label: "C w/o delta p, target placed by the visual fix", builder: c, hint: false, visual_fix: true}
