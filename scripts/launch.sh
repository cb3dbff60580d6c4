#!/usr/bin/env bash
# Launch a multi-process rigidswarm run: world-sim plus one agent process per robot,
# talking over iceoryx2 under a run id of their own.
#
#   scripts/launch.sh [CONFIG] [world-sim flags...]
#
# CONFIG defaults to configs/paper-six-quadrotors.toml. Flags go to world-sim (see
# `world-sim --help`: --mode, --duration, --seed, --out, --set, --on-agent-death, ...);
# --run-id, --mode and every --set are passed to the agents too. Builds the release
# binaries first (set RIGIDSWARM_NO_BUILD=1 to skip). Prints the run directory, waits,
# and exits with world-sim's status (0 completed, 1 failed, 2 bad config, 3 an agent died,
# 4 stopped by a signal). Ctrl-C or SIGTERM stops every process it started, by PID.
set -u

root=$(cd "$(dirname "$0")/.." && pwd)
config="$root/configs/paper-six-quadrotors.toml"
if [ $# -gt 0 ] && [ "${1#--}" = "$1" ]; then
  config=$1
  shift
fi
flags=("$@")

run_id=""
mode="lockstep"
out=""
agent_flags=()
for ((k = 0; k < ${#flags[@]}; k++)); do
  case "${flags[k]}" in
    --run-id) run_id=${flags[k + 1]:-} ;;
    --run-id=*) run_id=${flags[k]#--run-id=} ;;
    --mode) mode=${flags[k + 1]:-} ;;
    --mode=*) mode=${flags[k]#--mode=} ;;
    --out) out=${flags[k + 1]:-} ;;
    --out=*) out=${flags[k]#--out=} ;;
    --set) agent_flags+=(--set "${flags[k + 1]:-}") ;;
    --set=*) agent_flags+=("${flags[k]}") ;;
  esac
done
if [ -z "$run_id" ]; then
  run_id="$$-$(date +%s%N | tail -c 10)"
  flags+=(--run-id "$run_id")
fi
if [ -z "$out" ]; then
  out="$root/runs/$(basename "$config" .toml)-$(date -u +%Y%m%dT%H%M%SZ)-$run_id"
  flags+=(--out "$out")
fi

bin="$root/target/release"
if [ "${RIGIDSWARM_NO_BUILD:-0}" != 1 ]; then
  echo "launch: building release binaries..." >&2
  (cd "$root" && cargo build --release --quiet -p agents -p world-sim) || exit 1
fi

agents=$("$bin/world-sim" --config "$config" --print-agents "${agent_flags[@]}") || exit 2

# Resources of earlier runs whose processes died (e.g. kill -9), removed through iceoryx2.
"$bin/world-sim" --cleanup > /dev/null 2>&1 || true

ws_pid=""
agent_pids=()
stopping=0

stop_all() {
  stopping=1
  for pid in "$ws_pid" "${agent_pids[@]}"; do
    [ -n "$pid" ] && kill -TERM "$pid" 2> /dev/null
  done
}
trap stop_all INT TERM

"$bin/world-sim" --config "$config" "${flags[@]}" &
ws_pid=$!
for ((i = 0; i < agents; i++)); do
  "$bin/agent" --config "$config" --id "$i" --run-id "$run_id" --mode "$mode" "${agent_flags[@]}" &
  agent_pids+=($!)
done
echo "launch: run $run_id: world-sim (pid $ws_pid) and $agents agents (pids ${agent_pids[*]}); run directory $out" >&2

# `wait` returns early when a trapped signal arrives: wait again until world-sim is gone.
status=0
while kill -0 "$ws_pid" 2> /dev/null; do
  wait "$ws_pid"
  status=$?
done
wait "$ws_pid" 2> /dev/null && status=0 || status=${status}

# Agents end when world-sim sends its shutdown; give them a moment, then end them by PID.
deadline=$((SECONDS + 5))
for pid in "${agent_pids[@]}"; do
  while kill -0 "$pid" 2> /dev/null && [ $SECONDS -lt $deadline ]; do sleep 0.1; done
  kill -0 "$pid" 2> /dev/null && kill -TERM "$pid" 2> /dev/null
done
sleep 0.2
for pid in "${agent_pids[@]}"; do kill -0 "$pid" 2> /dev/null && kill -KILL "$pid" 2> /dev/null; done

for ((i = 0; i < agents; i++)); do
  wait "${agent_pids[i]}" 2> /dev/null
  code=$?
  if [ $code -gt 128 ] && [ $stopping -eq 0 ]; then
    sig=$((code - 128))
    echo "launch: agent $i (pid ${agent_pids[i]}) was killed by signal $sig ($(kill -l $sig 2> /dev/null || echo ?))" >&2
  elif [ $code -ne 0 ] && [ $code -le 128 ]; then
    echo "launch: agent $i (pid ${agent_pids[i]}) exited with status $code" >&2
  fi
done

"$bin/world-sim" --cleanup --run-id "$run_id" >&2 || true
echo "launch: world-sim exited with status $status; run directory $out" >&2
exit "$status"
