#!/usr/bin/env bash
# start.sh HOST PORT [TEAM] -- launch the team in the background; PIDs go to team.pids.
set -euo pipefail
HOST="${1:-127.0.0.1}"
PORT="${2:-3100}"
TEAM="${3:-Sprinters}"
DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
PY="$DIR/.venv/bin/python"
[ -x "$PY" ] || PY="$(command -v python3)"
PIDS="$DIR/team.pids"
if [ -s "$PIDS" ]; then
  echo "start.sh: $PIDS exists (team running?); run kill.sh first" >&2
  exit 1
fi
cd "$DIR"
exec "$PY" -m agent.team --host "$HOST" --port "$PORT" --team "$TEAM" --detach --pid-file "$PIDS"
