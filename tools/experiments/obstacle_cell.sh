#!/usr/bin/env bash
# One cell of the obstacle-feature comparison (docs/RESULTS.md, "Obstacles"): train MH-DDPG
# with the strong profile on TASK, evaluate it on the fixed evaluation episodes and measure
# where it loses its goals (tools/diagnose_hierarchy.py). Then `python tools/experiments/feature_table.py
# runs/obstacles/*/s0` prints the table.
#
#   bash tools/experiments/obstacle_cell.sh TASK [SEED=0] [EPISODES=3000] [OUT=runs/obstacles]
set -euo pipefail
task=$1; seed=${2:-0}; episodes=${3:-3000}; out=${4:-runs/obstacles}
dir=$out/$task/s$seed
bin=${BIN:-.venv/bin}
mkdir -p "$out"
export MUJOCO_GL=${MUJOCO_GL:-egl}
resume=(); [ -f "$dir/config.json" ] && resume=(--resume)
"$bin/mh-mujoco" train "$task" --algo mhddpg --profile strong --seed "$seed" \
    --episodes "$episodes" --num-envs 64 --out "$dir" --no-progress "${resume[@]}" \
    > "$out/$task.s$seed.log" 2>&1
"$bin/mh-mujoco" eval "$dir" --episodes 200 --seed 100000 --json > "$dir/eval.json"
"$bin/python" tools/diagnose_hierarchy.py "$dir" --episodes 200 --seed 100000 > "$dir/diagnose.json"
