#!/usr/bin/env bash
# Multi-process benchmarks, side by side in one run (not tests: figures, not verdicts):
#  1. real-time factor of the default 120 s scenario: in-process (`swarm sim`) and
#     lockstep with 7 processes (world-sim + 6 agents) on this machine;
#  2. realtime-mode world-sim loop jitter p50/p99 at 500 Hz (10 s);
#  3. one-way latency of an agent's state message against a bare iceoryx2 pair.
# Usage: scripts/bench-multiprocess.sh [CONFIG]
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
config=${1:-$root/configs/paper-six-quadrotors.toml}
cd "$root"
cargo build --release --quiet -p agents -p world-sim -p swarm-cli
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
field() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])" "$1" "$2"; }

echo "machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
target/release/swarm sim "$config" --out "$tmp/inproc" > /dev/null
RIGIDSWARM_NO_BUILD=1 scripts/launch.sh "$config" --out "$tmp/lockstep" > /dev/null 2>&1
printf '%-44s %10s\n' "default scenario, 120 s simulated" "real-time"
printf '%-44s %9.1fx\n' "  in-process (swarm sim, 1 core)" "$(field "$tmp/inproc/summary.json" realtime_factor)"
printf '%-44s %9.1fx\n' "  lockstep, 7 processes over iceoryx2" "$(field "$tmp/lockstep/summary.json" realtime_factor)"
cmp -s "$tmp/inproc/rigidity.csv" "$tmp/lockstep/rigidity.csv" && echo "  (time series identical bit for bit)"

# 500 Hz with the gains math.md validated at a 2 ms step.
RIGIDSWARM_NO_BUILD=1 scripts/launch.sh "$config" --mode realtime --duration 10 --out "$tmp/rt" \
  --set rates.agent_hz=500 --set consensus.gamma=100 --set consensus.k_p=100 --set consensus.k_i=40 \
  --set estimator.projected.k2=5 --set estimator.projected.k3=150 > /dev/null 2>&1
printf '%-44s p50 %.0f us, p99 %.0f us; %s dropped, %s late commands\n' "realtime mode at 500 Hz, loop jitter" \
  "$(field "$tmp/rt/summary.json" loop_jitter_p50_us)" "$(field "$tmp/rt/summary.json" loop_jitter_p99_us)" \
  "$(field "$tmp/rt/summary.json" messages_dropped)" "$(field "$tmp/rt/summary.json" messages_late)"

# The default scenario in realtime at its 1 kHz, 60 s: the share of agent ticks whose
# command did not reach world-sim in time (issue 11 aims at < 1 %).
RIGIDSWARM_NO_BUILD=1 scripts/launch.sh "$config" --mode realtime --duration 60 --out "$tmp/rt1k" > /dev/null 2>&1
python3 - "$tmp/rt1k/summary.json" "$tmp/rt1k/config.toml" <<'PY'
import json, sys, tomllib
s = json.load(open(sys.argv[1]))
c = tomllib.load(open(sys.argv[2], "rb"))
ticks = s["duration_s"] * c["rates"]["agent_hz"] * len(c["agents"]["positions"])
print(f"{'realtime mode at 1 kHz, 60 s, missed commands':<44} {s['messages_dropped']} of {ticks:.0f} agent ticks "
      f"({100 * s['messages_dropped'] / ticks:.2f} %), {s['messages_late']} late; "
      f"jitter p50 {s['loop_jitter_p50_us']:.0f} us, p99 {s['loop_jitter_p99_us']:.0f} us")
PY

cargo bench --quiet -p wire --bench latency 2> /dev/null | grep -v "^$"
