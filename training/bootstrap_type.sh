#!/usr/bin/env bash
# Sprint and stop models for robot type T from the scripted teachers alone (no PPO yet):
# clone runs/gait_type<T>_20s/best.json into a sprint learner (runs/sprint_type<T>_gait, 0 PPO
# steps; resume it with agent-train --resume to improve it), export it with its measured heading
# bias, then clone the hold-the-stop-pose teacher against that sprint (runs/stop_type<T>_pose).
#   nice -n 5 bash training/bootstrap_type.sh 1
set -euo pipefail
cd "$(dirname "$0")/.."
T=${1:?robot type}
BIN=${BIN:-.venv/bin}
TASK='{"fall_penalty": 1.0, "fall_up_z": 0.6}'
PPO='{"learning_rate": 1e-4, "target_kl": 0.015, "batch_size": 256}'
"$BIN/agent-train" sprint --robot-type "$T" --steps 0 --envs 128 --n-steps 64 --workers 2 --seed "$T" \
  --out "runs/sprint_type${T}_gait" --init-gait "runs/gait_type${T}_20s/best.json" --task-config "$TASK" --ppo-config "$PPO" --no-progress
"$BIN/agent-export" "runs/sprint_type${T}_gait" "models/sprint_type${T}.onnx" --measure-bias 64
"$BIN/agent-train" stop --robot-type "$T" --steps 0 --envs 32 --workers 2 --seed "$T" \
  --out "runs/stop_type${T}_clone" --sprint-model "models/sprint_type${T}.onnx" --init-stop slowdown --ppo-config '{"target_kl": 0.015}' --no-progress
"$BIN/agent-export" "runs/stop_type${T}_clone" "models/stop_type${T}.onnx"
