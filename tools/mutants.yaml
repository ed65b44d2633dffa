# The mutation check's mutants (tools/mutation_check.py): each one slip a reviewer might make, and the
# tests that should fail for it. `find` must occur exactly once in `file`.

# --- episode measures (ptm/nav/metrics.py) ---
- id: success_exclusive
  file: ptm/nav/metrics.py
  find: "return distance_m <= radius_m"
  replace: "return distance_m < radius_m"
  tests: [tests/test_metrics.py]
  why: "success radius made exclusive"
- id: spl_over_path_only
  file: ptm/nav/metrics.py
  find: "return float(succeeded) * shortest_m / max(travelled_m, shortest_m, 1e-9)"
  replace: "return float(succeeded) * shortest_m / max(travelled_m, 1e-9)"
  tests: [tests/test_metrics.py]
  why: "SPL divided by the path alone, not the longer of path and shortest path"
- id: spl_ignores_failure
  file: ptm/nav/metrics.py
  find: "return float(succeeded) * shortest_m / max(travelled_m, shortest_m, 1e-9)"
  replace: "return shortest_m / max(travelled_m, shortest_m, 1e-9)"
  tests: [tests/test_metrics.py]
  why: "SPL credits failed episodes"
- id: soft_spl_negative_progress
  file: ptm/nav/metrics.py
  find: "progress = max(0.0, 1.0 - final_distance_m / max(start_distance_m, 1e-9))"
  replace: "progress = 1.0 - final_distance_m / max(start_distance_m, 1e-9)"
  tests: [tests/test_metrics.py]
  why: "soft SPL's progress not clamped at 0"
- id: soft_spl_progress_over_shortest
  file: ptm/nav/metrics.py
  find: "progress = max(0.0, 1.0 - final_distance_m / max(start_distance_m, 1e-9))"
  replace: "progress = max(0.0, 1.0 - final_distance_m / max(shortest_m, 1e-9))"
  tests: [tests/test_metrics.py]
  why: "progress measured against the shortest path instead of the start distance"

# --- table summaries ---
- id: table1_success_max
  file: ptm/experiments/navigation.py
  find: 'success_pct=("success", lambda s: 100.0 * s.mean())'
  replace: 'success_pct=("success", lambda s: 100.0 * s.max())'
  tests: [tests/test_tables.py]
  why: "success aggregated as a max over episodes"
- id: table1_spl_max
  file: ptm/experiments/navigation.py
  find: 'spl=("spl", "mean")'
  replace: 'spl=("spl", "max")'
  tests: [tests/test_tables.py]
  why: "SPL aggregated as a max"
- id: table3_any_method_completed
  file: ptm/experiments/navigation.py
  find: "kept = paths[succeeded.all(axis=1)]"
  replace: "kept = paths[succeeded.any(axis=1)]"
  tests: [tests/test_tables.py]
  why: "Table 3 over episodes any method completed"
- id: table3_ratio_of_means
  file: ptm/experiments/navigation.py
  find: "relative = kept.div(kept[reference], axis=0) * 100.0"
  replace: "relative = kept / kept[reference].mean() * 100.0"
  tests: [tests/test_tables.py]
  why: "Table 3 as a ratio to the reference's mean path"
- id: table4_radius_exclusive
  file: ptm/experiments/localization.py
  find: 'frame = frame.assign(correct=frame["error_m"] <= radius_m)'
  replace: 'frame = frame.assign(correct=frame["error_m"] < radius_m)'
  tests: [tests/test_tables.py]
  why: "Table 4's radius made exclusive"
- id: table4_whole_house
  file: ptm/experiments/localization.py
  find: 'explored, house = frame[frame["space"] == "explored"], frame[frame["space"] == "house"]'
  replace: 'house, explored = frame[frame["space"] == "explored"], frame[frame["space"] == "house"]'
  tests: [tests/test_tables.py]
  why: "Table 4 over the whole house instead of the explored space"
- id: table2_temporal_neighbours
  file: ptm/experiments/connectivity.py
  find: "pairs = pairs[np.abs(pairs[:, 0] - pairs[:, 1]) > min_gap]"
  replace: "pairs = pairs[np.abs(pairs[:, 0] - pairs[:, 1]) >= min_gap]"
  tests: [tests/test_tables.py]
  why: "Table 2 counts temporal neighbours"
- id: table2_same_vertex_unconnected
  file: ptm/experiments/connectivity.py
  find: "    np.fill_diagonal(adjacency, True)\n"
  replace: ""
  tests: [tests/test_tables.py]
  why: "two observations of one vertex not counted as connected"
- id: table2_two_hops_one_hop
  file: ptm/experiments/connectivity.py
  find: "two_hops = (adjacency.astype(np.float32) @ adjacency.astype(np.float32)) > 0"
  replace: "two_hops = adjacency"
  tests: [tests/test_tables.py]
  why: "two-hop connectivity counted as one hop"

# --- the encoder's depth labels ---
- id: depth_bearings_reversed
  file: ptm/learn/samples.py
  find: "offsets = np.radians(fov_deg) * (0.5 - (np.arange(depth_bins) + 0.5) / depth_bins)"
  replace: "offsets = np.radians(fov_deg) * ((np.arange(depth_bins) + 0.5) / depth_bins - 0.5)"
  tests: [tests/test_depth.py]
  why: "depth bearings run right to left"
- id: free_distance_first_blocked
  file: ptm/sim/occupancy.py
  find: "reached = np.concatenate([[0.0], distances])[first]"
  replace: "reached = np.concatenate([distances, [max_m]])[first]"
  tests: [tests/test_depth.py]
  why: "free distance reported at the first blocked sample"

# --- the PTM builder (ptm/memory/ptm_builder.py) ---
- id: shortcut_threshold_inclusive
  file: ptm/memory/ptm_builder.py
  find: "if score > self.shortcut_threshold and not topo.graph.has_edge(t, vertex)\n"
  replace: "if score >= self.shortcut_threshold and not topo.graph.has_edge(t, vertex)\n"
  tests: [tests/test_memory.py, "-k", "not maps_built_over_a_houses_steps"]
  why: "a shortcut at exactly theta_shortcut"
- id: shortcut_min_gap
  file: ptm/memory/ptm_builder.py
  find: "older = [vertex for vertex in topo.vertices if vertex < t - self.min_gap]"
  replace: "older = [vertex for vertex in topo.vertices if vertex <= t - self.min_gap]"
  tests: [tests/test_memory.py, "-k", "not maps_built_over_a_houses_steps"]
  why: "shortcuts to vertices only min_gap steps back"
- id: shortcut_rotation_dropped
  file: ptm/memory/ptm_builder.py
  find: 'topo.add_edge(t, vertex, Pose(0.0, 0.0, turn), score, "shortcut")'
  replace: 'topo.add_edge(t, vertex, Pose(0.0, 0.0, 0.0), score, "shortcut")'
  tests: [tests/test_memory.py, "-k", "not maps_built_over_a_houses_steps"]
  why: "a shortcut's R estimate not stored"
- id: temporal_edge_skips_anchor
  file: ptm/memory/ptm_builder.py
  find: "relative = self.since_anchor.compose(step.odometry)"
  replace: "relative = step.odometry"
  tests: [tests/test_memory.py, "-k", "not maps_built_over_a_houses_steps"]
  why: "the next temporal edge forgets the motion since a removed anchor"
- id: single_neighbour_removed
  file: ptm/memory/ptm_builder.py
  find: "        if len(around) < 2:\n            return False\n"
  replace: "        if len(around) < 1:\n            return False\n"
  tests: [tests/test_memory.py, "-k", "not maps_built_over_a_houses_steps"]
  why: "a vertex with one neighbour may go"
- id: coverage_one_way
  file: ptm/memory/ptm_builder.py
  find: "            if to_vertex <= self.sparsify_threshold:\n                continue\n"
  replace: ""
  tests: [tests/test_memory.py, "-k", "not maps_built_over_a_houses_steps"]
  why: "a stand-in need not reach the vertex back"
- id: literal_some_pair
  file: ptm/memory/ptm_builder.py
  find: "            if (scores <= self.sparsify_threshold).any():\n                return None\n"
  replace: "            if (scores <= self.sparsify_threshold).all():\n                return None\n"
  tests: [tests/test_memory.py, "-k", "not maps_built_over_a_houses_steps"]
  why: "literal rule satisfied by some pair of neighbours"
- id: merged_edge_not_composed
  file: ptm/memory/ptm_builder.py
  find: 'topo.add_edge(j, k, topo.relative(j, vertex).compose(topo.relative(vertex, k)), score, "merged")'
  replace: 'topo.add_edge(j, k, topo.relative(j, vertex), score, "merged")'
  tests: [tests/test_memory.py, "-k", "not maps_built_over_a_houses_steps"]
  why: "a merged edge keeps only the first half of its path"
- id: newest_vertex_not_tested
  file: ptm/memory/ptm_builder.py
  find: "for vertex in topo.neighbours(t) + [t]:"
  replace: "for vertex in topo.neighbours(t):"
  tests: [tests/test_memory.py, "-k", "not maps_built_over_a_houses_steps"]
  why: "the newest vertex never tested for elimination"
- id: members_lost
  file: ptm/memory/ptm_builder.py
  find: "self.members[heir].extend(self.members.pop(vertex))"
  replace: "self.members.pop(vertex)"
  tests: [tests/test_memory.py, "-k", "not maps_built_over_a_houses_steps"]
  why: "a removed vertex's steps lose their representative"

# --- navigation (ptm/nav) ---
- id: hint_not_composed
  file: ptm/nav/navigators.py
  find: "hint = hint.after(odometry) if hint is not None else None"
  replace: "hint = hint"
  tests: [tests/test_nav.py, tests/test_controller_vision.py]
  why: "the pose hint never updated by odometry"
- id: hint_not_anchored
  file: ptm/nav/navigators.py
  find: "return PoseHint(anchor + metric.theta1, metric.distance)"
  replace: "return PoseHint(metric.theta1, metric.distance)"
  tests: [tests/test_nav.py, tests/test_controller_vision.py]
  why: "the hint not re-anchored by R at a vertex"
- id: replan_one_step_early
  file: ptm/nav/navigators.py
  find: "if falling > self.fall_steps:"
  replace: "if falling >= self.fall_steps:"
  tests: [tests/test_nav.py]
  why: "re-planning after 5 falling steps instead of more than 5"
- id: sptm_nearest_waypoint
  file: ptm/nav/navigators.py
  find: "            best = ahead\n"
  replace: "            best = ahead\n            break\n"
  tests: [tests/test_nav.py, "-k", "sptm"]
  why: "SPTM takes the nearest reachable waypoint, not the farthest"
- id: sptm_lowest_not_median
  file: ptm/nav/navigators.py
  find: "return int(chosen[len(chosen) // 2]) if len(chosen) else None"
  replace: "return int(chosen[0]) if len(chosen) else None"
  tests: [tests/test_nav.py, "-k", "sptm"]
  why: "SPTM localizes to the oldest of its best vertices, not their median"
- id: pose_hint_odometry_ignored
  file: ptm/models/components.py
  find: "return PoseHint.towards(self.as_point().relative_to(odometry))"
  replace: "return PoseHint.towards(self.as_point())"
  tests: [tests/test_nav.py]
  why: "PoseHint.after ignores the move"

# --- oracles (ptm/models/oracles.py) ---
- id: rotation_exact_anywhere
  file: ptm/models/oracles.py
  find: "close = np.hypot(*(a - b).T) <= self.overlap_m"
  replace: "close = np.hypot(*(a - b).T) >= 0.0"
  tests: [tests/test_oracle_limits.py]
  why: "R's oracle exact at any distance"
- id: oracle_c_sees_farther
  file: ptm/models/oracles.py
  find: "if here.distance(there) > self.sight_m:"
  replace: "if here.distance(there) > 2 * self.sight_m:"
  tests: [tests/test_oracle_limits.py]
  why: "the local oracle C sees its target twice as far"
- id: narrow_views_overlap_wider
  file: ptm/models/oracles.py
  find: "return gap < math.radians(fov_deg)"
  replace: "return gap < math.radians(2 * fov_deg)"
  tests: [tests/test_oracle_limits.py]
  why: "narrow views overlap up to two fields of view apart"
- id: l_curve_no_detour
  file: ptm/models/oracles.py
  find: "return base * np.exp(-(np.asarray(geodesic) - np.asarray(straight)) / self.detour_scale_m)"
  replace: "return base"
  tests: [tests/test_oracle_limits.py]
  why: "the oracle L ignores detours"

# --- motion ---
- id: no_turn_noise
  file: ptm/sim/motion.py
  find: "noise = self._noise(self.params.actuation_sigma_xy_m, self.params.actuation_sigma_theta_deg)"
  replace: "noise = self._noise(self.params.actuation_sigma_xy_m, 0.0)"
  tests: [tests/test_motion.py]
  why: "actuation noise without its heading term"
- id: noiseless_odometry
  file: ptm/sim/motion.py
  find: "reading = self._noise(self.params.odometry_sigma_xy_m, self.params.odometry_sigma_theta_deg)"
  replace: "reading = self._noise(0.0, 0.0)"
  tests: [tests/test_motion.py]
  why: "odometry reads the true motion"

# --- training ---
- id: returns_not_cut_at_episode_ends
  file: ptm/learn/actor_critic.py
  find: "running = reward + beyond + self.gamma * running * (1.0 - done)"
  replace: "running = reward + beyond + self.gamma * running"
  tests: ["tests/test_controller_vision.py::test_a_time_out_bootstraps_from_the_value_where_the_task_stopped"]
  why: "actor-critic returns run across episode ends"
- id: l_labels_inverted
  file: ptm/learn/train_reach.py
  find: 'np.tile(frame["reached"].to_numpy().astype(np.float32), len(fronts)),'
  replace: 'np.tile(1.0 - frame["reached"].to_numpy().astype(np.float32), len(fronts)),'
  tests: ["tests/test_learned.py::test_l_labels_are_the_trained_controllers_own_rollouts",
          "tests/test_learned.py::test_the_trained_l_and_r_beat_chance_on_the_test_houses",
          "tests/test_learned.py::test_l_trained_on_the_rollout_labels_alone_ranks_them"]
  why: "L trained on inverted labels"
- id: dagger_mix_constant
  file: ptm/learn/imitation.py
  find: "collect_round(self.policy, self.envs, self.steps, self.mix**number, self.seed * 7919 + number)"
  replace: "collect_round(self.policy, self.envs, self.steps, 1.0, self.seed * 7919 + number)"
  tests: ["tests/test_controller_vision.py::test_dagger_round_r_lets_the_teacher_drive_with_probability_mix_to_the_r"]
  why: "DAgger's teacher drives every round"
- id: held_out_teacher_drives
  file: ptm/learn/imitation.py
  find: "self.policy, self.validation_envs, self.validation_steps, 0.0,"
  replace: "self.policy, self.validation_envs, self.validation_steps, 1.0,"
  tests: ["tests/test_controller_vision.py::test_held_out_agreement_is_c_s_match_with_its_teacher_on_the_validation_house_c_drove"]
  why: "the held-out agreement measured on states the teacher drove to, not C"
- id: c_depth_loss_unweighted
  file: ptm/learn/modules.py
  find: 'loss = loss + hparams.depth * self._depth_loss(embedded, batch["depth"], stage)'
  replace: 'loss = loss + self._depth_loss(embedded, batch["depth"], stage)'
  tests: ["tests/test_controller_vision.py::test_c_s_depth_loss_adds_the_weighted_squared_error_of_its_free_distances"]
  why: "C's depth loss added without its weight"
- id: depth_table_chunk_offset
  file: ptm/learn/samples.py
  find: "chunk = np.arange(start, min(start + DEPTH_TABLE_CHUNK, nodes))"
  replace: "chunk = np.arange(min(start + DEPTH_TABLE_CHUNK, nodes) - start)"
  tests: ["tests/test_depth.py::test_a_view_depth_table_holds_every_node_and_heading_across_chunks"]
  why: "every chunk of the depth table ray-casts the first nodes again"

# --- the report's claims (ptm/report/stats.py) ---
- id: claim_by_mean
  file: ptm/report/stats.py
  find: "        shown += low > 0\n"
  replace: "        shown += sign * (cell_mean(first) - cell_mean(second)) > 0\n"
  tests: [tests/test_report.py, "-k", "bootstrap or claims or growth or independent"]
  why: "a claim decided by the mean difference, not its interval"
- id: interval_90_percent
  file: ptm/experiments/intervals.py
  find: "tail = 100.0 * (1.0 - LEVEL) / 2.0"
  replace: "tail = 100.0 * (1.0 - LEVEL)"
  tests: [tests/test_report.py, "-k", "bootstrap or claims or growth or independent"]
  why: "a 90 % interval reported as 95 %"
- id: differences_never_paired
  file: ptm/experiments/intervals.py
  find: "    if not same_units:\n"
  replace: "    if True:\n"
  tests: [tests/test_report.py, "-k", "paired"]
  why: "two methods on the same episodes resampled as if independent: their shared spread counted twice"
- id: paired_on_other_units
  file: ptm/experiments/intervals.py
  find: "        and set(zip(first[\"house\"], first[\"unit\"])) == set(zip(second[\"house\"], second[\"unit\"]))\n"
  replace: "\n"
  tests: [tests/test_report.py, "-k", "paired"]
  why: "cells of as many but different units paired on the ones they share"
- id: growth_by_mean
  file: ptm/report/stats.py
  find: "status = HOLDS if low > 0 and bounded else FAILS"
  replace: "status = HOLDS if np.nanmean(second - first) > 0 and bounded else FAILS"
  tests: [tests/test_report.py, "-k", "bootstrap or claims or growth or independent"]
  why: "the growth claim decided by its mean"
- id: table5_budget_off_by_one
  file: ptm/experiments/calibrate.py
  find: "    for _ in range(budget):\n"
  replace: "    for _ in range(budget + 1):\n"
  tests: [tests/test_tables.py]
  why: "Table 5's rollouts get one step more than their budget"
- id: r_labels_shifted
  file: ptm/learn/modules.py
  find: 'loss = nn.functional.cross_entropy(logits, batch["label"])'
  replace: 'loss = nn.functional.cross_entropy(logits, (batch["label"] + 1) % 4)'
  tests: ["tests/test_learned.py::test_the_trained_l_and_r_beat_chance_on_the_test_houses"]
  why: "R trained on labels shifted by one candidate"
- id: checkpoint_weights_not_loaded
  file: ptm/learn/store.py
  find: 'module.load_state_dict(stored["state_dict"])'
  replace: 'module.load_state_dict(module.state_dict())'
  tests: ["tests/test_learned.py::test_actor_critic_beats_a_random_policy"]
  why: "a network read back from its checkpoint keeps its random initial weights"
- id: c_reward_sign
  file: ptm/learn/control_env.py
  find: "reward, self._distance = self._distance - to_go - training.c.actor_critic.step_cost, to_go"
  replace: "reward, self._distance = to_go - self._distance - training.c.actor_critic.step_cost, to_go"
  tests: ["tests/test_learned.py::test_actor_critic_beats_a_random_policy"]
  why: "actor-critic rewarded for moving away from the target"
- id: supervised_weights_untrained
  file: ptm/learn/modules.py
  find: "return torch.optim.Adam(self.parameters(), lr=cast(AttributeDict, self.hparams).learning_rate)"
  replace: "return torch.optim.Adam(self.parameters(), lr=0.0)"
  tests: ["tests/test_learned.py::test_the_trained_l_and_r_beat_chance_on_the_test_houses"]
  why: "the supervised networks (encoder, L, R) keep their random initial weights"
# --- C's visual fix ---
- id: visual_fix_gate_inverted
  file: ptm/nav/navigators.py
  find: "if self.fix is None or score <= self.fix_threshold:"
  replace: "if self.fix is None or score >= self.fix_threshold:"
  tests: [tests/test_nav.py, "-k", "visual_fix"]
  why: "the fix places the next vertex while L says it is far, not near"
- id: visual_fix_turned_the_wrong_way
  file: ptm/models/learned.py
  find: "shift = round(-turn / (2 * math.pi) * bins) % bins"
  replace: "shift = round(turn / (2 * math.pi) * bins) % bins"
  tests: [tests/test_target_locator.py]
  why: "the target's panorama turned by minus R's estimate"
- id: visual_fix_ignores_visibility
  file: ptm/models/learned.py
  find: "        if visible <= 0:\n            return None\n"
  replace: ""
  tests: [tests/test_target_locator.py]
  why: "a target the locator says is out of sight is placed anyway"
- id: last_leg_no_fix
  file: ptm/nav/navigators.py
  find: "            if at_goal_vertex and self.fix is None:\n"
  replace: "            if at_goal_vertex:\n"
  tests: [tests/test_nav.py, "-k", "fix"]
  why: "the visual fix never asked on the last leg, so the no-hint C drives it blind"
- id: in_process_houses_on_every_thread
  file: ptm/experiments/common.py
  find: "        with threadpool_limits(STEP_THREADS):\n"
  replace: "        if True:\n"
  tests: [tests/test_parallel.py, "-k", "one_torch_and_blas_thread"]
  why: "an evaluation in one process runs its networks on every torch and BLAS thread (two to three times as slow)"
- id: swept_fix_gate_dropped
  file: ptm/experiments/common.py
  find: "fix_threshold=context.fix_threshold if fix is None else fix,"
  replace: "fix_threshold=context.fix_threshold,"
  tests: [tests/test_sweep.py, "-k", "visual_fix_gate"]
  why: "a method's swept theta_fix never reaches the navigator, so the study searches a knob that does nothing"
- id: registry_version_by_name_only
  file: ptm/tracking/models.py
  find: "found = client.search_model_versions(f\"name = '{name}' and tags.{DIGEST_TAG} = '{digest}'\")"
  replace: "found = client.search_model_versions(f\"name = '{name}'\")"
  tests: [tests/test_registry.py, "-k", "evaluation_run"]
  why: "the report names the latest version of a network, not the one whose weights made the table"
- id: registry_digest_of_nothing
  file: ptm/learn/fitting.py
  find: "DIGEST_TAG: sha256_file(path)}"
  replace: "DIGEST_TAG: sha256_file(path)[:16]}"
  tests: [tests/test_registry.py, "-k", "registered_from"]
  why: "a version's digest tag no longer names the weights file it was logged from"
- id: l_calibration_ignored
  file: ptm/experiments/factory.py
  find: "return LearnedReachability(self.nets[\"l\"], self.calibration)"
  replace: "return LearnedReachability(self.nets[\"l\"])"
  tests: [tests/test_l_calibration.py, "-k", "navigation"]
  why: "navigators read L's raw sigmoid, so the calibrated thresholds mean other distances again"
- id: l_calibrated_on_test_houses
  file: ptm/learn/train_reach.py
  find: "\"val\",\n        params.training.l.calibration_pairs,"
  replace: "\"test\",\n        params.training.l.calibration_pairs,"
  tests: [tests/test_l_calibration.py, "-k", "maximum_likelihood"]
  why: "L calibrated on the test houses it is then scored on"
- id: platt_without_intercept
  file: ptm/models/platt.py
  find: "return ScoreCalibration(slope, float(model.intercept_[0]))"
  replace: "return ScoreCalibration(slope, 0.0)"
  tests: [tests/test_l_calibration.py, "-k", "logistic or maximum_likelihood"]
  why: "Platt scaling fitted with its intercept dropped"
- id: plan_ignores_target_cpus
  file: ptm/plan/predict.py
  find: "measured if work.parallel == 1 and measured is not None else min(cpus, work.parallel)"
  replace: "measured if work.parallel == 1 and measured is not None else work.parallel"
  tests: [tests/test_plan.py]
  why: "a fan-out stage planned over all its items at once, whatever CPUs it is given"
- id: plan_fixed_cost_dropped
  file: ptm/plan/predict.py
  find: "                a + variable,"
  replace: "                variable,"
  tests: [tests/test_plan.py]
  why: "a stage's fixed cost (start-up, set-up) left out of its planned wall time"
- id: l_alignment_worst_rotation
  file: ptm/models/networks.py
  find: "profile.argmax(1)[:, None, None]"
  replace: "profile.argmin(1)[:, None, None]"
  tests: [tests/test_networks.py, "-k", "alignment"]
  why: "L reads the two panoramas' direction cosines at their worst rotation instead of their best"
- id: l_alignment_maxima_swapped
  file: ptm/models/networks.py
  find: "cosines.amax(2).sort(1).values, cosines.amax(1).sort(1).values"
  replace: "cosines.amax(1).sort(1).values, cosines.amax(2).sort(1).values"
  tests: [tests/test_networks.py, "-k", "alignment"]
  why: "each of A's directions' best match in B read as B's in A"
- id: l_numpy_alignment_worst_rotation
  file: ptm/models/learned.py
  find: "at_best = by_rotation[np.arange(len(cosines)), profile.argmax(1)]"
  replace: "at_best = by_rotation[np.arange(len(cosines)), profile.argmin(1)]"
  tests: [tests/test_networks.py]
  why: "the navigators' numpy L reads the cosines at the worst rotation, unlike the network it stands for"
- id: geodesic_reward_ignored
  file: ptm/learn/control_env.py
  find: 'if self.params.training.c.actor_critic.reward == "euclidean":'
  replace: 'if True:'
  tests: ["tests/test_controller_vision.py::test_the_geodesic_reward_is_progress_on_the_distance_round_the_walls"]
  why: "actor-critic rewarded on the straight distance when the geodesic was asked for"
- id: collision_cost_ignored
  file: ptm/learn/control_env.py
  find: "reward -= training.c.actor_critic.collision_cost if collided else 0.0"
  replace: "reward -= 0.0"
  tests: ["tests/test_controller_vision.py::test_a_step_that_meets_an_obstacle_costs_the_collision_cost"]
  why: "a step into an obstacle costs nothing whatever training.c.actor_critic.collision_cost says"
- id: steer_tolerance_dropped
  file: ptm/models/oracles.py
  find: "knowledge = LocalKnowledge(oracle.c_sense_m, oracle.c_sight_m, fov_deg, oracle.c_steer_tolerance_deg)"
  replace: "knowledge = LocalKnowledge(oracle.c_sense_m, oracle.c_sight_m, fov_deg, None)"
  tests: ["tests/test_oracle_limits.py::test_the_local_oracle_c_goes_forward_only_while_its_target_lies_within_its_steer_tolerance"]
  why: "the local oracle C steers with half a turn whatever oracle.c_steer_tolerance_deg says"
- id: expert_tolerance_ignored
  file: ptm/data/expert.py
  find: "self.tolerance = math.radians(motion.turn_deg / 2 if tolerance_deg is None else tolerance_deg)"
  replace: "self.tolerance = math.radians(motion.turn_deg / 2)"
  tests: ["tests/test_oracle_limits.py::test_the_local_oracle_c_goes_forward_only_while_its_target_lies_within_its_steer_tolerance"]
  why: "the expert ignores the steer tolerance it is given"
- id: collided_inverted
  file: ptm/learn/control_env.py
  find: "collided = world.collisions > collisions"
  replace: "collided = world.collisions == collisions"
  tests: ["tests/test_controller_vision.py::test_a_step_that_meets_an_obstacle_costs_the_collision_cost"]
  why: "the steps that met no obstacle are the ones charged the collision cost"
- id: plan_sequences_ignored
  file: ptm/plan/work.py
  find: "    return houses * (params.explore.sequences_per_house if spec.evaluator in BY_SEQUENCE else 1)"
  replace: "    return houses"
  tests: [tests/test_plan.py]
  why: "an evaluation that repeats on every exploration sequence planned as if it ran on one"
- id: slice_counts_unscaled
  file: ptm/plan/slice.py
  find: "round(value_at(resolved, key) * fraction)"
  replace: "round(value_at(resolved, key))"
  tests: [tests/test_plan.py]
  why: "a slice that runs the whole profile's counts, so the plan scales a full run by the fraction again"
- id: teacher_reader_misaligned
  file: ptm/diagnose/c_teacher.py
  find: "return reader.predict(embeddings.reshape(-1, embeddings.shape[-1])).reshape(len(embeddings), -1)"
  replace: "return reader.predict(embeddings.transpose(1, 0, 2).reshape(-1, embeddings.shape[-1])).reshape(len(embeddings), -1)"
  tests: ["tests/test_controller_vision.py::test_the_teacher_probe_reads_each_direction_with_one_shared_reader"]
  why: "the read free distances are laid out direction-major, so each state's column holds another state's reading"
- id: probe_collisions_uncounted
  file: ptm/experiments/control_probes.py
  find: "collided[first + index] += bool(info[\"collided\"])"
  replace: "collided[first + index] += bool(done)"
  tests: ["tests/test_controller_vision.py::test_the_probes_count_the_steps_that_met_an_obstacle"]
  why: "the probes count the steps that ended a task instead of those that met an obstacle"
- id: collisions_tabled_as_shares
  file: ptm/report/build.py
  find: "collided_pct=100.0 * run.table[\"collisions_per_step\"]"
  replace: "collided_pct=run.table[\"collisions_per_step\"]"
  tests: ["tests/test_report.py::test_the_vision_probes_collisions_are_tabled_by_method_and_distance_in_percent"]
  why: "the report's collision table prints shares under a percent heading"
- id: head_loaded_in_training_mode
  file: ptm/models/trained.py
  find: "    return TrainedHead(network, hparams, head.eval())"
  replace: "    return TrainedHead(network, hparams, head)"
  tests: ["tests/test_trained_heads.py::test_each_network_loads_as_its_head_alone_and_computes_what_its_module_computes"]
  why: "navigation's heads keep batch norm in training mode, normalising by each batch"
- id: fix_answer_kept_whatever_the_turn
  file: ptm/models/learned.py
  find: "        key = (digest(_embedding(current), _embedding(target)), shift)"
  replace: "        key = (digest(_embedding(current), _embedding(target)), 0)"
  tests: ["tests/test_target_locator.py::test_the_fix_answers_a_view_seen_again_at_the_same_turn_without_the_locator_and_asks_it_at_another"]
  why: "an oracle R's other turn for a view seen before gets the old placement"
- id: rotation_kept_for_the_first_b
  file: ptm/models/learned.py
  find: "        key = digest(_embedding(a, self._own), _embedding(b, self._own))"
  replace: "        key = digest(_embedding(a, self._own))"
  tests: ["tests/test_learned.py::test_learned_rotation_recovers_known_rolls_exactly"]
  why: "R answers every later b with the first b's rotations"
- id: probe_shares_merged_in_share_order
  file: ptm/experiments/control_probes.py
  find: "{probe: shared[probe] for probe in probes})"
  replace: "dict(zip(probes, shared.values())))"
  tests: ["tests/test_controller_vision.py::test_probes_shared_out_to_workers_give_the_outcomes_of_one_process"]
  why: "probes shared out come back under each other's names"
- id: best_validation_not_reloaded
  file: ptm/learn/fitting.py
  find: "    module.load_state_dict(kept[\"state_dict\"])"
  replace: "    kept.pop(\"state_dict\")"
  tests: ["tests/test_learned.py::test_a_fit_keeping_its_best_validation_holds_the_weights_of_that_update"]
  why: "a fit that keeps its best validation ships its last update's weights"
- id: actor_critic_keeps_its_worst_validation
  file: ptm/learn/train_control.py
  find: "keep_best=(\"val_success\", \"max\")"
  replace: "keep_best=(\"val_success\", \"min\")"
  tests: ["tests/test_learned.py::test_actor_critic_keeps_the_update_that_drove_the_validation_house_best"]
  why: "C keeps the update that drove the validation house worst"
- id: true_depth_of_the_next_heading
  file: ptm/diagnose/c_true_depth.py
  find: "np.concatenate([table, depths.astype(table.dtype)], axis=2)"
  replace: "np.concatenate([table, np.roll(depths, 1, axis=1).astype(table.dtype)], axis=2)"
  tests: [tests/test_true_depth.py]
  why: "each row followed by the free distances of the next heading's view, not its own"
- id: true_depth_c_in_the_pipeline_store
  file: ptm/diagnose/c_true_depth.py
  find: "    with tracking_at(f\"sqlite:///{(scratch / 'mlflow.db').resolve()}\"):\n        summary = train(widened, scratch, \"c\")\n"
  replace: "    summary = train(widened, scratch, \"c\")\n"
  tests: [tests/test_true_depth.py]
  why: "the scratch C registered as a version of the pipeline's ptm-c"
- id: teacher_blocked_judged_where_it_plans
  file: ptm/models/oracles.py
  find: "blocked = stayed_put(self._last, true_pose)"
  replace: "blocked = stayed_put(self._last, plan_from or true_pose)"
  tests: ["tests/test_oracle_limits.py::test_the_local_oracle_c_plans_from_the_pose_it_is_given_and_judges_a_blocked_step_by_its_true_one"]
  why: "the local oracle C judges a blocked step by the pose it plans from, not by where it stands"
- id: view_pose_keeps_the_true_heading
  file: ptm/learn/embeddings.py
  find: "wrap_angle(2 * math.pi * front / self.bins)"
  replace: "wrap_angle(theta)"
  tests: [tests/test_view_pose.py]
  why: "the pose an observation is read from keeps the agent's heading instead of its heading bin's"
- id: expert_probe_blocked_by_batch_place
  file: ptm/experiments/control_probes.py
  find: "            self._last[env] = (pose.x, pose.y, action)"
  replace: "            self._last[envs[0]] = (pose.x, pose.y, action)"
  tests: ["tests/test_controller_vision.py::test_the_expert_probe_judges_a_blocked_step_by_the_env_that_took_it"]
  why: "the expert probe keeps every env's last step under the batch's first env"

# --- the visual fix's flow bearing (ptm/models/flow_bearing.py, ptm/models/learned.py, ptm/config.py) ---
- id: flow_bearing_mirrored
  file: ptm/models/flow_bearing.py
  find: "return math.atan2(-q, p)"
  replace: "return math.atan2(q, p)"
  tests: [tests/test_flow_bearing.py]
  why: "the fitted sine read with the wrong sign: the bearing mirrored about the heading"
- id: flow_bearing_unweighted
  file: ptm/models/flow_bearing.py
  find: "np.linalg.lstsq(design * weights[:, None], offsets * weights, rcond=None)"
  replace: "np.linalg.lstsq(design, offsets, rcond=None)"
  tests: [tests/test_flow_bearing.py]
  why: "every direction's offset counted alike, however poorly it matched"
- id: flow_offsets_from_worst_match
  file: ptm/models/flow_bearing.py
  find: "return offsets[matches.argmax(1)].astype(np.float64)"
  replace: "return offsets[matches.argmin(1)].astype(np.float64)"
  tests: [tests/test_flow_bearing.py]
  why: "each direction's offset taken at its worst match"
- id: fix_ignores_flow_window
  file: ptm/models/learned.py
  find: "        if not self.flow_window:\n"
  replace: "        if self.flow_window:\n"
  tests: [tests/test_flow_bearing.py]
  why: "the fix takes the flow bearing exactly when it was not asked to"
- id: flow_window_check_off_by_one
  file: ptm/config.py
  find: "self.flow_window_bins < 1:"
  replace: "self.flow_window_bins < 0:"
  tests: [tests/test_flow_bearing.py]
  why: "a flow window that rounds to no bin let through"
- id: norms_keep_lagging_statistics
  file: ptm/learn/train_control.py
  find: "callbacks=[RoundNorms(data)],"
  replace: "callbacks=[],"
  tests: ["tests/test_controller_vision.py::test_c_imitated_on_micro_reaches_near_targets_more_often_than_random_actions"]
  why: "imitation's C acts on its batch norms' lagging running averages (micro's C then always turns)"
- id: norms_recalibrated_in_eval_mode
  file: ptm/learn/norms.py
  find: "        self.train(module.training)  # update_bn restores the wrapper's mode, so the module keeps its own\n"
  replace: "        self.train(True)\n"
  tests: [tests/test_norms.py]
  why: "a module in eval mode is left training after its batch norms are re-estimated"
- id: probe_interval_from_another_distance
  file: ptm/diagnose/c_vision.py
  find: "        cell = intervals[np.isclose(intervals[\"setting\"], centre)]\n"
  replace: "        cell = intervals\n"
  tests: ["tests/test_controller_vision.py::test_a_probe_s_interval_is_the_bootstrap_over_its_pairs_at_that_distance"]
  why: "every distance of a probe gets the interval of its first distance"
- id: norms_draw_from_the_global_generator
  file: ptm/learn/imitation.py
  find: "            generator=torch.Generator().manual_seed(self.seed + number),\n"
  replace: ""
  tests: ["tests/test_controller_vision.py::test_the_norms_re_estimate_serves_the_round_s_labels_shuffled_and_draws_nothing_from_torch_s_generator"]
  why: "the re-estimate's loader draws from torch's global generator and shifts the actor-critic's action draws"
- id: critic_warm_up_moves_the_trunk
  file: ptm/learn/actor_critic.py
  find: "        self._train_trunk(self.global_step >= self.critic_warmup)\n"
  replace: ""
  tests: ["tests/test_controller_vision.py::test_the_critic_s_warm_up_moves_the_value_alone_and_the_first_acting_update_moves_the_trunk"]
  why: "the critic's warm-up trains the shared trunk on the value's loss alone and moves the imitated C's actions"
- id: trunk_stays_frozen_after_the_warm_up
  file: ptm/learn/actor_critic.py
  find: "            self._train_trunk(True)\n"
  replace: "            pass\n"
  tests: ["tests/test_controller_vision.py::test_the_critic_s_warm_up_moves_the_value_alone_and_the_first_acting_update_moves_the_trunk"]
  why: "the policy gradient never reaches the trunk after the critic's warm-up"
- id: oracle_l_beside_the_learned_c_keeps_the_oracle_c_s_curve
  file: ptm/experiments/context.py
  find: "            curves = components.oracle_l_curves(self.curves, l_of_learned_c)\n"
  replace: "            curves = self.curves\n"
  tests: ["tests/test_learned.py::test_an_oracle_l_beside_the_learned_c_follows_that_c_s_own_rollouts"]
  why: "the ablation's oracle L beside the learned C follows the local oracle C's reach, not the C that drives"
- id: controller_curve_fitted_to_the_far_pairs_alone
  file: ptm/learn/train_reach.py
  find: "    curve = fit_rollouts(frame, params_curve(params))\n"
  replace: "    curve = fit_rollouts(frame[frame[\"geodesic_m\"] > frame[\"geodesic_m\"].median()], params_curve(params))\n"
  tests: ["tests/test_learned.py::test_an_oracle_l_beside_the_learned_c_follows_that_c_s_own_rollouts"]
  why: "the oracle L's curve for the trained C is fitted to part of its rollouts and mispredicts the near ones"
- id: oracle_c_and_l_share_the_map_of_the_oracle_l_beside_the_learned_c
  file: ptm/experiments/methods.py
  find: "        groups.setdefault((frozenset(method.oracles) & MAP_ROLES, handed.curves), (handed, []))[1].append(method)\n"
  replace: "        groups.setdefault((frozenset(method.oracles) & MAP_ROLES, context.curves), (handed, []))[1].append(method)\n"
  tests: ["tests/test_learned.py::test_ablation_methods_that_differ_only_in_c_share_the_map_their_own_l_and_r_build"]
  why: "the ablation's oracle C and L row navigates on the map of the oracle L fitted to the learned C"
- id: sighted_c_asks_the_fix_at_the_gate
  file: ptm/models/sighted.py
  find: "        if float(self.reach.scores(current, self._asked)[0]) <= self.fix_threshold:\n"
  replace: "        if float(self.reach.scores(current, self._asked)[0]) < self.fix_threshold:\n"
  tests: ["tests/test_sighted.py::test_c_without_delta_p_drives_with_no_hint_while_the_fix_sees_nothing_or_l_is_at_or_below_the_gate"]
  why: "C w/o delta p with the visual fix places its target where L scores it only at the gate"
- id: sighted_c_keeps_c_without_delta_p_when_the_fix_sees
  file: ptm/models/sighted.py
  find: "        return self.hinted.act(current, target, placed)\n"
  replace: "        return self.blind.act(current, target, None)\n"
  tests: ["tests/test_sighted.py::test_the_hinted_c_drives_on_the_fix_s_placement_while_l_is_above_the_gate_and_the_fix_sees"]
  why: "the fix's placement never reaches the hinted C: Table 5's fix row is C w/o delta p"
- id: table5_ignores_the_visual_fix
  file: ptm/experiments/controller.py
  find: "    fix = context.fix() if method.visual_fix else None\n"
  replace: "    fix = None\n"
  tests: ["tests/test_sighted.py::test_table5_s_fix_method_is_the_sighted_controller_on_the_learned_networks_and_plain_c_without_the_fix"]
  why: "Table 5's visual-fix row runs C w/o delta p"
- id: frozen_view_rows_follow_the_agent
  file: ptm/learn/control_env.py
  find: "        table, seen, shown = self._task_house.table, self.agent_view_pose(), self.target_view_pose()\n"
  replace: "        table, seen, shown = self._task_house.table, self.pose, self.target_view_pose()\n"
  tests: ["tests/test_controller_vision.py::test_the_probes_replace_the_input_they_name"]
  why: "the sighted probe's fix reads the agent's moving view while C's views stay frozen"
- id: sighted_probe_drops_the_fix_s_placement
  file: ptm/experiments/control_probes.py
  find: "            inputs[:, -POSE_FEATURES:] = np.stack([hint_vector(hint) for hint in placed if hint is not None])\n"
  replace: "            pass\n"
  tests: ["tests/test_controller_vision.py::test_the_sighted_probe_hands_c_the_fix_s_placement_as_its_hint_and_the_rest_to_c_without_delta_p"]
  why: "the hinted C drives the sighted probe on C w/o delta p's zero hint instead of the fix's placement"
- id: sighted_probe_fixes_with_the_fix_off
  file: ptm/experiments/control_probes.py
  find: "    if not params.nav.fix.enabled:\n        return None\n"
  replace: "    if False:\n        return None\n"
  tests: ["tests/test_controller_vision.py::test_without_the_visual_fix_the_sighted_probes_are_c_without_delta_p"]
  why: "nav.fix.enabled: false leaves the sighted probes placing targets by the fix"
- id: probe_target_observation_made_anew_each_step
  file: ptm/learn/control_env.py
  find: "        if self._target_observation is None:\n"
  replace: "        if True:\n"
  tests: ["tests/test_controller_vision.py::test_the_probes_replace_the_input_they_name"]
  why: "every step hands the sighted probe's L a new target object, whose parts it keeps: memory grows with the steps"

# --- Table 3 like with like, SPTM's training frames ---
- id: table3_own_paths_over_failures_too
  file: ptm/experiments/navigation.py
  find: 'successes = rows[rows["success"].astype(bool)]'
  replace: "successes = rows"
  tests: [tests/test_tables.py]
  why: "each method's path over the shortest path averaged over its failures as well as its successes"
- id: report_min_units_ignored
  file: ptm/report/build.py
  find: "if count < fewest:"
  replace: "if count < 0:"
  tests: [tests/test_report.py]
  why: "a table cell on fewer units than its experiment needs printed as measured"
- id: claim_min_units_ignored
  file: ptm/report/stats.py
  find: "if fewest < min_units:"
  replace: "if fewest < 0:"
  tests: [tests/test_report.py]
  why: "a claim decided on fewer units than its experiment needs"
- id: sptm_runs_without_trajectories
  file: ptm/data/observations.py
  find: 'if (house_dir / "trajectories.parquet").is_file():'
  replace: "if False:"
  tests: [tests/test_sptm_frames.py]
  why: "SPTM's networks never see the expert trajectories"
- id: sptm_swept_reach_ignored
  file: ptm/experiments/common.py
  find: "nav.sptm.waypoint_threshold if reach is None else reach,"
  replace: "nav.sptm.waypoint_threshold,"
  tests: [tests/test_sweep.py]
  why: "a swept s_reach never reaches SPTM's navigator"
- id: sptm_probe_random_first_is_first
  file: ptm/diagnose/sptm.py
  find: 'out["random_first"].append(float(reach.scores(context.random_observation(rng), [second])[0]))'
  replace: 'out["random_first"].append(float(reach.scores(first, [second])[0]))'
  tests: [tests/test_diagnose_sptm.py]
  why: "the probe's replaced input is the input itself"
- id: sptm_siamese_distance_signed
  file: ptm/models/learned.py
  find: "mine * parts, np.abs(mine - parts)]"
  replace: "mine * parts, mine - parts]"
  tests: [tests/test_networks.py]
  why: "navigation's siamese retrieval reads a signed difference where the network learned its size"

# --- the pipeline bench (ptm/bench/pipeline.py) ---
- id: bench_ratio_inverted
  file: ptm/bench/pipeline.py
  find: "return round(this / other, 3) if other > 0 else None"
  replace: "return round(other / this, 3) if this > 0 else None"
  tests: [tests/test_bench_pipeline.py]
  why: "the ratio printed as the other commit's time over this tree's"
- id: bench_this_tree_is_head
  file: ptm/bench/pipeline.py
  find: "        copy_tree_files(repo, root)\n"
  replace: "        extract_commit(repo, 'HEAD', root)\n"
  tests: [tests/test_bench_pipeline.py]
  why: "this tree benched as its last commit, leaving out the changes not yet committed"
- id: bench_upstream_dropped
  file: ptm/bench/pipeline.py
  find: "                frontier += upstream[stage]"
  replace: "                frontier += []"
  tests: [tests/test_bench_pipeline.py]
  why: "a named stage run without the stages it needs"
- id: bench_data_from_runs_upstream
  file: ptm/bench/pipeline.py
  find: "kept = set(order) & set(targets or ()) if upstream_done else set(order)"
  replace: "kept = set(order)"
  tests: [tests/test_bench_pipeline.py]
  why: "with a finished run's data, the stages before the named ones run again and count in its time"
- id: worker_cpu_unrecorded
  file: ptm/profiling.py
  find: "requester is not None and requester.pid == os.getppid()"
  replace: "requester is None or requester.pid != os.getppid()"
  tests: [tests/test_bench_pipeline.py]
  why: "the fork server's workers leave their CPU seconds out of a stage's"

# --- the swapped-panorama probe (ptm/experiments/navigation.py) ---
- id: swapped_panoramas_not_applied
  file: ptm/experiments/navigation.py
  find: "shown = swapped_panoramas(topo, source.context, source.sequence, length) if method.swapped_panoramas else topo"
  replace: "shown = topo"
  tests: [tests/test_swapped_panoramas.py]
  why: "the probe's rows navigate the map as it is, so they read as the learned row"
- id: swapped_panoramas_same_places_every_length
  file: ptm/experiments/navigation.py
  find: "spawn_key=(37, zlib.crc32(context.name.encode()), sequence, length)"
  replace: "spawn_key=(37, zlib.crc32(context.name.encode()), sequence)"
  tests: [tests/test_swapped_panoramas.py]
  why: "every exploration length's map shows the same random places"
- id: timing_leaves_out_workers_cpu
  file: ptm/cli/output.py
  find: "cpu_seconds() - cpu_started + workers_cpu_s()"
  replace: "cpu_seconds() - cpu_started"
  tests: [tests/test_bench_pipeline.py]
  why: "a stage's timing counts the verb's process alone, not the pool workers that did its work"

# --- SPTM's own encoders (ptm/learn/train_sptm.py, ptm/models/learned.py) ---
- id: own_encoder_rows_not_read
  file: ptm/models/learned.py
  find: "return (network or str(module.hparams[\"network\"])) if module.hparams.get(\"end_to_end\") else None"
  replace: "return None"
  tests: [tests/test_sptm_own_encoder.py]
  why: "SPTM's networks trained on their own encoders' views navigate on the shared encoder's rows"
- id: own_cache_through_shared_encoder
  file: ptm/learn/train_sptm.py
  find: "encoder = cast(ViewEncoder, module.encoder)  # built with end_to_end"
  replace: "from ptm.learn.store import load_weights, weights_path; encoder = load_weights(weights_path(data_dir, \"encoder\"), \"encoder\", ViewEncoder)"
  tests: [tests/test_sptm_own_encoder.py]
  why: "the own cache is computed with the shared encoder the network started from, not the one it trained"
- id: own_rows_not_turned_for_cross_check
  file: ptm/experiments/localization.py
  find: "own = {network: turned(row) for network, row in observation.own_embeddings.items()}"
  replace: "own = dict(observation.own_embeddings)"
  tests: [tests/test_memory.py]
  why: "a query turned for R's cross-check keeps its own-encoder rows facing the old way"
- id: own_rows_not_saved_with_map
  file: ptm/memory/map_io.py
  find: "    for network in sorted(owners):  # the rows of networks with encoders of their own (`ptm.learn.own_cache`)"
  replace: "    for network in sorted(owners)[:0]:"
  tests: [tests/test_memory.py]
  why: "a saved map drops its vertices' own-encoder rows, so SPTM with its own encoders cannot read a loaded map"
- id: end_to_end_l_calibrated_on_shared_cache
  file: ptm/learn/train_reach.py
  find: "summary.update(calibrated_quality(params, data_dir, module, lambda names, houses: own_tables(data_dir, names)))"
  replace: "summary.update(calibrated_quality(params, data_dir, module, shared_tables))"
  tests: [tests/test_end_to_end_navigation.py]
  why: "an L trained end to end is calibrated on the shared encoder's rows instead of its own"
- id: end_to_end_r_reads_shared_rows
  file: ptm/models/learned.py
  find: "self._own = own_encoder_of(module, \"r\")"
  replace: "self._own = None"
  tests: [tests/test_end_to_end_navigation.py]
  why: "R trained end to end navigates on the shared encoder's rows"
- id: sptm_probe_place_ceiling_reversed
  file: ptm/diagnose/sptm.py
  find: "\"auc_temporal_place\": auc(temporal, -distance),"
  replace: "\"auc_temporal_place\": auc(temporal, distance),"
  tests: [tests/test_diagnose_sptm.py]
  why: "the place ceiling ranks far pairs as the likelier positives"
- id: sptm_probe_turn_band_drops_its_top
  file: ptm/diagnose/sptm.py
  find: "for chosen in [(turn >= low) & ((turn < high) | (high == TURN_BANDS_DEG[-1][1]))]"
  replace: "for chosen in [(turn >= low) & (turn < high)]"
  tests: [tests/test_diagnose_sptm.py]
  why: "pairs facing exactly opposite ways fall out of every heading band"
- id: pair_cache_never_read
  file: ptm/experiments/pair_cache.py
  find: "    if not path.is_file():\n        return\n    try:"
  replace: "    if path.is_file() or not path.is_file():\n        return\n    try:"
  tests: [tests/test_pair_cache.py]
  why: "kept pairs are never read: every later build asks L and R again"
- id: pair_cache_keeps_only_this_process
  file: ptm/experiments/pair_cache.py
  find: "    fill_from(path, scores, turns)\n    arrays"
  replace: "    arrays"
  tests: [tests/test_pair_cache.py]
  why: "a process writing its pairs drops those another process kept since"
- id: pair_cache_key_ignores_the_steps
  file: ptm/experiments/pair_cache.py
  find: "        digest.update(observation.embedding.tobytes())"
  replace: "        digest.update(b\"\")"
  tests: [tests/test_pair_cache.py]
  why: "two sequences of equal length share one file of pairs"
- id: graph_without_r_drops_shortcuts
  file: ptm/memory/ptm_builder.py
  find: "            return np.full(len(others), np.nan)"
  replace: "            return np.full(len(others), 0.0)"
  tests: [tests/test_memory.py]
  why: "a graph built without R gives its shortcuts a made-up rotation of 0"
- id: episode_cache_never_read
  file: ptm/experiments/episode_cache.py
  find: "    if not path.is_file():\n        return None"
  replace: "    if path.is_file() or not path.is_file():\n        return None"
  tests: [tests/test_pair_cache.py]
  why: "kept navigation episodes are never read: Table 3 runs Table 1's SPTM episodes again"
- id: episode_key_ignores_the_data
  file: ptm/experiments/episode_cache.py
  find: "        \"data\": data_digest(str(Path(data_dir).resolve())),"
  replace: "        \"data\": \"\","
  tests: [tests/test_pair_cache.py]
  why: "episodes kept for one set of networks are read for retrained ones"
- id: episode_key_ignores_the_method
  file: ptm/experiments/episode_cache.py
  find: "        \"method\": method.model_dump(mode=\"json\", exclude={\"id\", \"label\"}),"
  replace: "        \"method\": method.builder,"
  tests: [tests/test_pair_cache.py]
  why: "two methods of one builder read each other's episodes"
- id: episode_key_misses_a_rewritten_file
  file: ptm/experiments/episode_cache.py
  find: "    stamps = tuple((path.relative_to(root).as_posix(), path.stat().st_size, path.stat().st_mtime_ns) for path in files)"
  replace: "    stamps = tuple((path.relative_to(root).as_posix(), 0, 0) for path in files)"
  tests: [tests/test_pair_cache.py]
  why: "a process that outlives a retraining reads the episodes kept for the old networks"
- id: verbs_leave_the_allocator_alone
  file: ptm/cli/__init__.py
  find: "    keep_freed_memory()\n    profile_process()"
  replace: "    profile_process()"
  tests: [tests/test_allocator.py]
  why: "every verb maps and faults in each large batch afresh: half the embeddings stage is system time"
- id: workers_leave_the_allocator_alone
  file: ptm/parallel/workers.py
  find: "    keep_freed_memory()\n    profile_process()"
  replace: "    profile_process()"
  tests: [tests/test_allocator.py]
  why: "pool and Ray workers map and fault in each large block afresh"
- id: mallopt_keeps_nothing
  file: ptm/allocator.py
  find: "    return bool(libc.mallopt(M_MMAP_MAX, 0)) and"
  replace: "    return bool(libc.mallopt(M_MMAP_MAX, 65536)) and"
  tests: [tests/test_allocator.py]
  why: "large blocks are still mapped afresh"
- id: env_workers_get_each_other_s_actions
  file: ptm/learn/env_group.py
  find: "        for connection, share in zip(self._connections, self._shares):"
  replace: "        for connection, share in zip(self._connections, self._shares[::-1]):"
  tests: [tests/test_controller_vision.py]
  why: "each worker steps its environments with the other share's actions"
- id: env_workers_never_start
  file: ptm/learn/env_group.py
  find: "        if workers <= 1:\n            return cls(envs.build(houses, range(count)), [], [])"
  replace: "        if workers <= 99:\n            return cls(envs.build(houses, range(count)), [], [])"
  tests: [tests/test_controller_vision.py]
  why: "parallel.env_workers is ignored: C's environments step in the training's process"
- id: training_ignores_its_threads
  file: ptm/learn/train.py
  find: "    with torch_threads(params.training.threads or torch.get_num_threads()):"
  replace: "    with torch_threads(torch.get_num_threads()):"
  tests: [tests/test_training_threads.py]
  why: "a training's sums split over as many threads as the machine has cores, so its weights differ by machine"
- id: updated_params_unvalidated
  file: ptm/config.py
  find: "        return Params.model_validate(data)\n    except ValidationError as exc:\n        raise _format(exc, \"updated params\", {}, params.profile) from None\n"
  replace: "        return Params.model_construct(**data)\n    except ValidationError as exc:\n        raise _format(exc, \"updated params\", {}, params.profile) from None\n"
  tests: ["tests/test_config.py::test_updated_sets_a_dotted_key_validated_and_leaves_the_rest"]
  why: "a changed value skips the checks a params file's values get"
- id: shadowed_edit_taken_silently
  file: ptm/config.py
  find: "        if key in override and key in old and old[key] != value:\n"
  replace: "        if False:\n"
  tests: ["tests/test_config.py::test_an_edit_of_a_base_key_the_profile_sets_is_named_with_the_profile_s_key"]
  why: "a -S of a base key the profile sets passes and does nothing (issue 66)"
- id: spec_error_keeps_the_union_tag
  file: ptm/experiments/spec.py
  find: "        raise spec_error(path, exc, tagged=True) from None\n"
  replace: "        raise spec_error(path, exc) from None\n"
  tests: ["tests/test_cli.py::test_a_bad_experiment_file_is_a_one_line_error_naming_file_and_key"]
  why: "a bad evaluator is reported at no key, a bad option under the evaluator's tag"
- id: registry_alias_unset
  file: ptm/tracking/models.py
  find: "        client.set_registered_model_alias(name, tags[\"profile\"], version)\n"
  replace: "        pass\n"
  tests: ["tests/test_registry.py::test_each_network_is_registered_from_its_weights_and_loads_back_as_the_same_function"]
  why: "models:/ptm-<network>@<profile> names no version (issue 66)"
- id: params_key_twice_taken
  file: ptm/config.py
  find: "            if key in seen:\n"
  replace: "            if False:\n"
  tests: ["tests/test_config.py::test_a_key_twice_an_infinite_value_or_a_profile_by_set_is_refused_naming_it"]
  why: "a key written twice in params.yaml is read as its last value, silently (issue 67)"
- id: index_names_unchecked
  file: ptm/sim/house.py
  find: "        if unsafe:\n            raise ArtifactError(f\"{index}: splits.{split}: {unsafe[0]!r} is no house name"
  replace: "        if False:\n            raise ArtifactError(f\"{index}: splits.{split}: {unsafe[0]!r} is no house name"
  tests: [tests/test_bad_names.py]
  why: "a crafted envs/index.json names houses outside the data folder (issue 67)"
- id: episode_noise_shared_by_every_episode
  file: ptm/experiments/context.py
  find: "spawn_key=(43, zlib.crc32(self.name.encode()), sequence, episode)"
  replace: "spawn_key=(43, zlib.crc32(self.name.encode()), sequence)"
  tests: [tests/test_lockstep.py]
  why: "every episode of a sequence meets the same motion noise"
- id: lockstep_answers_one_task_at_a_time
  file: ptm/models/lockstep.py
  find: "        return self.requests.pop(key)"
  replace: "        return [self.requests[key].pop(0)] if len(self.requests[key]) > 1 else self.requests.pop(key)"
  tests: [tests/test_lockstep.py, "-k", "not micro and not table and not group and not noise and not navigation"]
  why: "lockstep runs each task's product alone: the same answers, nothing batched"
- id: lockstep_takes_the_first_kind_not_the_largest
  file: ptm/models/lockstep.py
  find: "        key = max(self.requests, key=lambda kind: len(self.requests[kind]))"
  replace: "        key = next(iter(self.requests))"
  tests: [tests/test_lockstep.py, "-k", "not micro and not table and not group and not noise and not navigation"]
  why: "tasks that alternate between kinds split among them instead of gathering at each"
- id: lockstep_answers_in_another_order
  file: ptm/models/lockstep.py
  find: "    return [(index, answer[bounds[at] : bounds[at + 1]]) for at, (index, _) in enumerate(requests)]"
  replace: "    return [(index, answer[bounds[at] : bounds[at + 1]]) for at, (index, _) in zip(range(len(requests))[::-1], requests)]"
  tests: [tests/test_lockstep.py, "-k", "not micro and not table and not group and not noise and not navigation"]
  why: "each task gets another task's rows of a batched product"
- id: lockstep_batches_across_cohorts
  file: ptm/models/lockstep.py
  find: "                waiting.add(index, cohort_of[index], outcome)"
  replace: "                waiting.add(index, 0, outcome)"
  tests: [tests/test_lockstep.py, "-k", "not micro and not table and not group and not noise and not navigation"]
  why: "a group's products batch other groups' rows, so its rows hang on what runs beside it"
- id: lockstep_starts_every_task_at_once
  file: ptm/models/lockstep.py
  find: "        for _ in range(width):"
  replace: "        for _ in range(len(tasks)):"
  tests: [tests/test_lockstep.py, "-k", "not micro and not table and not group and not noise and not navigation"]
  why: "every task of a cohort starts at once: a sequence's queries hold their rows together (a tiny Table 4 worker ran out of memory)"
- id: memo_keeps_the_last_answer
  file: ptm/models/memo.py
  find: "        if key in self._answers:\n            return self._answers[key]\n        size"
  replace: "        size"
  tests: [tests/test_memo.py]
  why: "tasks in lockstep that computed one key each keep their own answer, so later readers get the last one's"
- id: memo_keeps_past_its_capacity
  file: ptm/models/memo.py
  find: "        if self._bytes + size <= self.capacity:"
  replace: "        if True:"
  tests: [tests/test_memo.py]
  why: "a memo grows without bound (an SPTM memory's rows for every view of a long run)"
- id: reach_memo_keyed_by_the_tuple_not_its_views
  file: ptm/models/learned.py
  find: "        views_digest = digest(*(self._views(obs) for obs in candidates))"
  replace: "        views_digest = str(id(candidates)).encode()"
  tests: [tests/test_networks.py, "-k", "tuple"]
  why: "another episode's tuple of the same vertices scores them again instead of reading the memo"
- id: group_context_hands_out_new_components
  file: ptm/experiments/context.py
  find: "        if self._handed is None or set(roles) & self.components.oracles:"
  replace: "        if True:"
  tests: [tests/test_lockstep.py, "-k", "share"]
  why: "each episode's navigator gets an L, R and fix of its own, so a group's episodes share none of their answers"
- id: oracles_share_one_seed_across_episodes
  file: ptm/experiments/navigation.py
  find: "        evaluation, context, shown, method, context.episode_seed(source.sequence, episode.number)"
  replace: "        evaluation, context, shown, method, 0"
  tests: [tests/test_lockstep.py, "-k", "oracles_draw"]
  why: "every episode's oracle R draws the same random angles, not its own"
- id: fix_oracle_r_draws_as_the_navigator_s
  file: ptm/experiments/factory.py
  find: "self.rotation(house, seed + 1)"
  replace: "self.rotation(house, seed)"
  tests: [tests/test_lockstep.py, "-k", "oracles_draw"]
  why: "the visual fix's oracle R draws the very angles of the navigator's own R"
- id: sptm_scores_its_whole_memory_every_step
  file: ptm/nav/navigators.py
  find: "        missing = [name for name in names if name not in self._known]"
  replace: "        self.whole_memory()\n        missing = [name for name in names if name not in self._known]"
  tests: [tests/test_nav.py, "-k", "whole_memory"]
  why: "SPTM scores all of its memory on steps its last path already places it (twice the head's rows)"
