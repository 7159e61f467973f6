#!/usr/bin/env bash
# Scripted-gait teachers for robot types given as arguments (default 1 2 3 4), each adapted
# from the type-0 gait: 8 s episodes (no noise, 1 repeat: the open-loop gait is deterministic),
# then 20 s episodes with action noise 0.02 over 3 repeats. Writes runs/gait_type<T>{,_20s}/.
#   nice -n 5 bash training/gait_pipeline.sh 1 2 3 4
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
INIT=${INIT:-runs/gait_type0_20s/best.json}
for t in "${@:-1 2 3 4}"; do
  for T in $t; do
    "$PY" -m training.gait_search --robot-type "$T" --out "runs/gait_type$T" --init "$INIT" \
      --episode-s 8 --sigma 0.3 --popsize 24 --repeats 1 --generations "${GENS_8S:-80}" --seed "$T"
    "$PY" -m training.gait_search --robot-type "$T" --out "runs/gait_type${T}_20s" --init "runs/gait_type$T/best.json" \
      --episode-s 20 --sigma 0.1 --popsize 16 --repeats 3 --action-noise 0.02 --generations "${GENS_20S:-15}" --seed "$T"
  done
done
