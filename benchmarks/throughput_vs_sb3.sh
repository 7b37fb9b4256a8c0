#!/usr/bin/env bash
# This trainer's DQN and SB3's DQN with the same RL Zoo settings, side by side on the 2 cores (one thread each,
# started together), training only: frames/s of each and their ratio. SB3 is not a dependency:
#   pip install --target /tmp/sb3 --no-deps stable-baselines3==2.9.2 pandas
#   SB3_PATH=/tmp/sb3 bash benchmarks/throughput_vs_sb3.sh mountaincar_dqn MountainCar-v0 20000
# Arguments after the third are more overrides for this trainer (e.g. to set SB3's update schedule).
set -euo pipefail
cd "$(dirname "$0")/.."
experiment=$1 env_id=$2 frames=$3
shift 3
out=$(mktemp -d)
PYTHONPATH=${SB3_PATH:?set SB3_PATH to where stable-baselines3 is} OMP_NUM_THREADS=1 \
    .venv/bin/python benchmarks/sb3_reference.py "$env_id" 0 "$frames" > "$out/sb3.json" &
.venv/bin/python sota-implementations/train.py experiment="$experiment" method=none total_frames="$frames" \
    eval.every_frames=$((frames * 10)) eval.episodes=1 num_threads=1 progress_bar=false \
    hydra.run.dir="$out/ours" "$@" > /dev/null 2>&1
wait
ours=$(tail -1 "$out/ours/logs/scalars/perf/frames_per_s.csv" | cut -d, -f2)
.venv/bin/python - "$out/sb3.json" "$ours" <<'PY'
import json, sys
sb3 = json.load(open(sys.argv[1]))["frames_per_s"]
ours = float(sys.argv[2])
print(f"this trainer {ours:.0f} frames/s, SB3 {sb3:.0f} frames/s, ratio (this / SB3) {ours / sb3:.2f}")
PY
