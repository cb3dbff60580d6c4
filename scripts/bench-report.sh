#!/usr/bin/env bash
# `swarm report` cost per row, side by side in one run: the default scenario logged for
# 30 s (1 500 rows) and for 120 s (6 000 rows), each report timed three times, the
# fastest kept; prints the time per row of each and their ratio (linear in rows: ≈ 1).
# Usage: scripts/bench-report.sh [SWARM_BINARY]
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
swarm=${1:-}
if [ -z "$swarm" ]; then
  cargo build --release --quiet -p swarm-cli
  swarm=target/release/swarm
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
target/release/swarm sim configs/paper-six-quadrotors.toml --duration 30 --out "$tmp/r1500" > /dev/null 2>&1
target/release/swarm sim configs/paper-six-quadrotors.toml --duration 120 --out "$tmp/r6000" > /dev/null 2>&1
best() {
  local dir=$1 best=""
  for _ in 1 2 3; do
    local start end t
    start=$(date +%s%N)
    "$swarm" report "$dir" > /dev/null 2>&1
    end=$(date +%s%N)
    t=$(((end - start) / 1000))
    if [ -z "$best" ] || [ "$t" -lt "$best" ]; then best=$t; fi
  done
  echo "$best"
}
echo "machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg); binary $swarm"
a=$(best "$tmp/r1500")
b=$(best "$tmp/r6000")
python3 - "$a" "$b" << 'PY'
import sys
a, b = (int(x) for x in sys.argv[1:])
pa, pb = a / 1500, b / 6000
print(f"swarm report, 1 500 rows: {a / 1e6:.3f} s ({pa:.0f} us/row)")
print(f"swarm report, 6 000 rows: {b / 1e6:.3f} s ({pb:.0f} us/row)")
print(f"per-row ratio 6 000 / 1 500: {pb / pa:.2f}")
PY
