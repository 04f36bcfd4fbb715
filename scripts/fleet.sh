#!/usr/bin/env bash
# Start N local simulated daemons on port bases 12000, 12010, ... (websocket P, gRPC P+1, UDP P+2),
# print their websocket URLs (comma-separated, ready for `mios-learn run --agents`), and stop them
# all on Ctrl-C (SIGINT/SIGTERM).
#   scripts/fleet.sh [N=3] [--scene insertion] [--mode fast] [--base 12000] [--dir DIR]
set -euo pipefail

N=3
SCENE=insertion
MODE=fast
BASE=12000
DIR="${TMPDIR:-/tmp}/mios-fleet"
if [[ $# -gt 0 && "$1" =~ ^[0-9]+$ ]]; then N=$1; shift; fi
while [[ $# -gt 0 ]]; do
  case "$1" in
    --scene) SCENE=$2; shift 2 ;;
    --mode) MODE=$2; shift 2 ;;
    --base) BASE=$2; shift 2 ;;
    --dir) DIR=$2; shift 2 ;;
    -h|--help) sed -n 2,5p "$0"; exit 0 ;;
    *) echo "fleet.sh: unknown option $1" >&2; exit 2 ;;
  esac
done
if (( N < 1 )); then echo "fleet.sh: N must be >= 1" >&2; exit 2; fi

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PY="${PYTHON:-$ROOT/.venv/bin/python}"
[[ -x "$PY" ]] || PY=python3
mkdir -p "$DIR"

PIDS=()
stop_all() {
  trap - INT TERM EXIT
  for pid in "${PIDS[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  for pid in "${PIDS[@]}"; do wait "$pid" 2>/dev/null || true; done
  echo "fleet stopped" >&2
}
trap stop_all INT TERM EXIT

for ((i = 0; i < N; i++)); do
  P=$((BASE + 10 * i))
  D="$DIR/agent$i"
  mkdir -p "$D"
  "$PY" -m mios.cli serve --name "agent$i" --port-base "$P" --mode "$MODE" --scene "$SCENE" \
    --data-dir "$D/memory" >"$D/stdout.log" 2>"$D/stderr.log" &
  PIDS+=($!)
done

URLS=()
for ((i = 0; i < N; i++)); do
  D="$DIR/agent$i"
  for _ in $(seq 1 600); do
    if grep -q '^ready ' "$D/stdout.log" 2>/dev/null; then break; fi
    if ! kill -0 "${PIDS[$i]}" 2>/dev/null; then
      echo "fleet.sh: agent$i exited before ready:" >&2; tail -n 20 "$D/stderr.log" >&2; exit 1
    fi
    sleep 0.1
  done
  LINE=$(grep -m1 '^ready ' "$D/stdout.log") || { echo "fleet.sh: agent$i not ready" >&2; exit 1; }
  echo "$LINE" >&2
  URLS+=("$(echo "$LINE" | awk '{print $3}')")
done

(IFS=,; echo "${URLS[*]}")
echo "fleet of $N up (logs in $DIR); Ctrl-C stops it" >&2
wait
