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
