# hand-eval --check thresholds for the short sample replay used by the tests/CI: the real graph on 0.5 s of
# bags/user1_motion_a with the true user1 profile (tests/hand_eval/test_eval_replay.py).  Observed there on the
# shared 2-core machine: joint MAE mean ~2 deg (max ~5), wrist ~3 mm, AND ~95 %, XOR/2 ~3.5 %, no drops, e2e
# median 80-260 ms.  Metric names as in metrics.json; dotted names reach nested values (latency_ms.end_to_end.p95).
# Each entry: {max: x} or {min: x}.
joint_mae_deg_mean: {max: 8.0}
joint_mae_deg_max: {max: 20.0}
wrist_trans_err_mm_mean: {max: 10.0}
silhouette_and_mean: {min: 0.85}
silhouette_xor_mean: {max: 0.12}
# Every set is answered: the first one too (the retargeter judges a frame with its own tracking_ok, and the
# tracker's input watchdog does not take a replay's first /clock for a lost input), and every estimate commanded:
# no set held (the reason of a held set is in frames_held_by_reason).
frames_dropped: {max: 0}
frames_held: {max: 0}
lockstep_timeouts: {max: 0}
latency_ms_median: {max: 500.0}
