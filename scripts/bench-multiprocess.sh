#!/usr/bin/env bash
# Multi-process benchmarks, side by side in one run (not tests: figures, not verdicts):
#  1. real-time factor of the default 120 s scenario: in-process (`swarm sim`) and
#     lockstep with 7 processes (world-sim + 6 agents) on this machine;
#  2. realtime-mode world-sim loop jitter p50/p99 at 500 Hz (10 s);
#  3. realtime missed agent ticks, 60 s: the default scenario at 1 kHz and the 200 Hz
#     profile;
#  4. one-way latency of an agent's state message against a bare iceoryx2 pair.
# Usage: scripts/bench-multiprocess.sh [CONFIG]
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
config=${1:-$root/configs/paper-six-quadrotors.toml}
cd "$root"
cargo build --release --quiet -p agent -p world-sim -p swarm-cli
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

# 500 Hz with the gains docs/design/math.md validated at a 2 ms step.
RIGIDSWARM_NO_BUILD=1 scripts/launch.sh "$config" --mode realtime --duration 10 --out "$tmp/rt" \
  --set rates.agent_hz=500 --set consensus.gamma=100 --set consensus.k_p=100 --set consensus.k_i=40 \
  --set estimator.projected.k2=5 --set estimator.projected.k3=150 > /dev/null 2>&1
printf '%-44s p50 %.0f us, p99 %.0f us; %s dropped, %s late commands\n' "realtime mode at 500 Hz, loop jitter" \
  "$(field "$tmp/rt/summary.json" loop_jitter_p50_us)" "$(field "$tmp/rt/summary.json" loop_jitter_p99_us)" \
  "$(field "$tmp/rt/summary.json" messages_dropped)" "$(field "$tmp/rt/summary.json" messages_late)"

# Realtime, 60 s each, side by side: the default scenario at its 1 kHz and the 200 Hz
# profile (docs/reference/processes.md, `agent`): the share of agent ticks whose command did not reach
# world-sim in time (issue 11 aims at < 1 %).
profile_200hz=(--set rates.agent_hz=200 --set consensus.gamma=60 --set consensus.k_p=40
  --set consensus.k_i=16 --set estimator.position_gain=0.8 --set estimator.projected.k1=60
  --set estimator.projected.k2=3.5 --set estimator.projected.k3=100
  --set controller.barrier_margin=2.5)
missed() {
  python3 - "$1/summary.json" "$1/config.toml" "$2" <<'PY'
import json, sys, tomllib
s = json.load(open(sys.argv[1]))
c = tomllib.load(open(sys.argv[2], "rb"))
ticks = s["duration_s"] * c["rates"]["agent_hz"] * len(c["agents"]["positions"])
print(f"{sys.argv[3]:<44} {s['messages_dropped']} of {ticks:.0f} agent ticks "
      f"({100 * s['messages_dropped'] / ticks:.2f} %), {s['messages_late']} late; "
      f"jitter p50 {s['loop_jitter_p50_us']:.0f} us, p99 {s['loop_jitter_p99_us']:.0f} us")
PY
}
RIGIDSWARM_NO_BUILD=1 scripts/launch.sh "$config" --mode realtime --duration 60 --out "$tmp/rt1k" > /dev/null 2>&1
missed "$tmp/rt1k" "realtime at 1 kHz, 60 s, missed commands"
RIGIDSWARM_NO_BUILD=1 scripts/launch.sh "$config" --mode realtime --duration 60 --out "$tmp/rt200" \
  "${profile_200hz[@]}" > /dev/null 2>&1
missed "$tmp/rt200" "realtime, 200 Hz profile, 60 s, missed"

cargo bench --quiet -p wire --bench latency 2> /dev/null | grep -v "^$"
