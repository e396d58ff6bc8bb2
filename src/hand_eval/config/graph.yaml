# The graph's parameter overrides: hand-launch and hand-eval start every node with
#   --ros-args --params-file src/hand_eval/config/graph.yaml   (installed: share/hand_eval/config/graph.yaml)
# Only values that differ from a node's declared defaults are listed, each with its reason; every other parameter
# keeps the default of its config dataclass (the generated <package>/config/*.yaml files list them all).
# Keys use the `/**/<node>` wildcard so the file also works under `hand-launch --namespace NS`.
# hand-eval adds `-p use_sim_time:=true` and `carver image_qos:=reliable` for replay.
# tests/test_params_files.py checks that every name here is declared, of the right type and in range.

/**/hand_ukf_tracker:
  ros__parameters:
    profile: user1               # the bundled sample bags are user1's; hand-eval --profile sets another
