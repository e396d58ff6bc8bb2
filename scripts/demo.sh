#!/usr/bin/env bash
# README's first command (`make demo`), the main job: set up, calibrate user1 from bags/, evaluate motions A, B and
# C end to end through the real graph (carver -> tracker -> retargeter as separate processes over DDS, lock-step
# replay), print the summary table and write the report to out/ (out/summary.md, out/<bag>/report.html).
# Extra arguments go to hand-eval (e.g. `bash scripts/demo.sh --rate 1` for a real-rate replay).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
source scripts/env.sh
if [ ! -d bags/user1_calib ] || [ ! -d bags/user1_motion_a ] || [ ! -d bags/user1_motion_b ] || [ ! -d bags/user1_motion_c ]; then
  echo "[demo] generating the sample bags (hand-sim make-bags)"
  .venv/bin/python -m hand_sim.cli make-bags --out bags
fi
start=$(date +%s)
.venv/bin/python -m hand_eval.cli bags/user1_motion_a bags/user1_motion_b bags/user1_motion_c \
  --calibrate bags/user1_calib --name user1 -o out "$@"
echo "[demo] done in $(( $(date +%s) - start )) s: out/summary.md, out/user1_motion_{a,b,c}/report.html"
