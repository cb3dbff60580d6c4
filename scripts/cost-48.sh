#!/usr/bin/env bash
# Instructions per tick at 48 robots: 20 s of configs/lattice-48.toml under callgrind, by
# each SWARM given (a `swarm` built from some commit; the first is the base) side by side,
# then each one's drive loop (`sim::drive`, inclusive: the agents' steps, the wire's
# encoding and decoding, the world's sensing and step, the recorder's share of the tick),
# its agents' steps and the whole process, per tick and as a ratio to the first. Counts
# do not depend on the machine's load. Made docs/results/2026-12-24-cost-48.md.
#
#   scripts/cost-48.sh OUT_DIR SWARM [SWARM ...]
#
# About 5 min per build on this 2-core machine, two at a time.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: scripts/cost-48.sh OUT_DIR SWARM [SWARM ...]}
shift
(($# > 0)) || { echo "usage: scripts/cost-48.sh OUT_DIR SWARM [SWARM ...]" >&2; exit 2; }
command -v valgrind > /dev/null || { echo "cost-48.sh: valgrind not found" >&2; exit 1; }
mkdir -p "$out"
duration=20
agent_hz=$(sed -n 's/^agent_hz *= *\([0-9.]*\).*/\1/p' configs/lattice-48.toml | head -1)
ticks=$(python3 -c "print(round($duration * ${agent_hz:-1000}))")
pids=()
for i in $(seq 1 $#); do
    swarm=${!i}
    valgrind --tool=callgrind --callgrind-out-file="$out/$i.callgrind" \
        "$swarm" sim configs/lattice-48.toml --duration "$duration" --out "$out/run-$i" \
        --force > "$out/$i.log" 2>&1 &
    pids+=($!)
    if (( ${#pids[@]} == $(nproc) )); then wait "${pids[@]}"; pids=(); fi
done
((${#pids[@]} == 0)) || wait "${pids[@]}"
inclusive() { # FILE PATTERN -> instructions of the first function matching PATTERN
    awk -v pattern="$2" '$0 ~ pattern {gsub(",", "", $1); print $1; exit}' "$1.inclusive"
}
echo "| build | drive loop, G | per tick, M | ratio | agents' steps, G | process, G |"
echo "|---|---|---|---|---|---|"
base_drive=
for i in $(seq 1 $#); do
    file="$out/$i.callgrind"
    callgrind_annotate --inclusive=yes "$file" > "$file.inclusive" 2> /dev/null
    drive=$(inclusive "$file" 'sim::drive::drive \[')
    steps=$(inclusive "$file" 'Agent::step_inner \[')
    total=$(inclusive "$file" 'PROGRAM TOTALS')
    base_drive=${base_drive:-$drive}
    python3 - "${!i}" "$drive" "${steps:-0}" "$total" "$base_drive" "$ticks" <<'EOF'
import sys
name, drive, steps, total, base, ticks = sys.argv[1], *map(int, sys.argv[2:])
print(f"| {name} | {drive / 1e9:.2f} | {drive / ticks / 1e6:.3f} | {drive / base:.3f} "
      f"| {steps / 1e9:.2f} | {total / 1e9:.2f} |")
EOF
done | tee "$out/cost.md"
