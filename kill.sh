#!/usr/bin/env bash
# kill.sh -- stop exactly the players start.sh recorded in team.pids (nothing else).
set -uo pipefail
DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
PIDS="$DIR/team.pids"
[ -f "$PIDS" ] || { echo "kill.sh: no $PIDS" >&2; exit 0; }
mapfile -t pids < <(grep -E '^[0-9]+$' "$PIDS")
for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
for _ in $(seq 20); do
  alive=0
  for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
  [ "$alive" = 0 ] && break
  sleep 0.1
done
for pid in "${pids[@]}"; do kill -KILL "$pid" 2>/dev/null || true; done
rm -f "$PIDS"
