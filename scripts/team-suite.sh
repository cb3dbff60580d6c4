#!/usr/bin/env bash
# Team steering on the generated suite: every scenario of `swarm generate` (its defaults)
# with controller.steering = "team", the barrier law, decentralized; then the tables of
# scripts/suite-table.py and the scenarios whose oscillation median is over 0.05.
#
#   scripts/team-suite.sh [OUT_DIR] [LABEL=SUITE_DIR ...]
#
# OUT_DIR (default runs/team-suite-<UTC time>) gets scenarios/ and team/. Earlier suite
# directories given as LABEL=DIR (this script's team/ of another build, say) are tabled
# beside it. Then the open field: operators going east, no obstacles, every family at
# 6, 12, 24 and 48 robots, two seeds (open-scenarios/, open/), and its follow ratios.
# Last the other rotations: `--variants 4 --seeds 2` less the scenarios of the first
# suite (other families and rooms for every size and motion, 144 scenarios per seed:
# rotations-s1/, rotations-s2/ and their team-rotations-s*/). Then the operators at
# 1 m/s (`--seeds 2 --speed 1.0`: fast-scenarios/, team-fast/). About 60 min on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/team-suite-$(date -u +%Y%m%dT%H%M%SZ)}
shift || true
cargo build --release -q -p swarm-cli
swarm=target/release/swarm
mkdir -p "$out"
"$swarm" generate --out "$out/scenarios"
"$swarm" batch "$out/scenarios" --jobs "$(nproc)" --out "$out/team" --force \
    --set controller.steering=team || true
python3 scripts/suite-table.py "$@" "team=$out/team" | tee "$out/tables.md"
echo
echo "Oscillation median over 0.05:"
for dir in "${@#*=}" "$out/team"; do
    python3 - "$dir" <<'PY'
import json, sys
rows = json.load(open(f"{sys.argv[1]}/suite_summary.json"))["rows"]
high = sorted((r["name"], r["oscillation_median"]) for r in rows if (r.get("oscillation_median") or 0) > 0.05)
print(f"- {sys.argv[1]}: {len(high)}: " + ", ".join(f"{n} {o:.3f}" for n, o in high))
PY
done | tee -a "$out/tables.md"

echo
"$swarm" generate --out "$out/open-scenarios" --sizes 6,12,24,48 --rooms none \
    --motions east --full --seeds 2
"$swarm" batch "$out/open-scenarios" --jobs "$(nproc)" --out "$out/open" --force \
    --set controller.steering=team || true
echo "Open field, operators east (follow ratio: lowest, median per size; sound):" | tee -a "$out/tables.md"
python3 - "$out/open" <<'PY' | tee -a "$out/tables.md"
import json, statistics, sys
rows = json.load(open(f"{sys.argv[1]}/suite_summary.json"))["rows"]
for n in sorted({r["n"] for r in rows}):
    mine = [r for r in rows if r["n"] == n]
    ratios = [r["follow_ratio"] for r in mine]
    sound = sum(1 for r in mine if r["status"] == "sound")
    print(f"- {n} robots: {min(ratios):.3f}, {statistics.median(ratios):.3f}; {sound}/{len(mine)} sound")
PY

echo
"$swarm" generate --out "$out/rotations" --variants 4 --seeds 2
for seed in 1 2; do
    mkdir -p "$out/rotations-s$seed"
    for file in "$out"/rotations/*-s"$seed".toml; do
        if [ ! -e "$out/scenarios/$(basename "$file")" ]; then mv "$file" "$out/rotations-s$seed/"; fi
    done
    "$swarm" batch "$out/rotations-s$seed" --jobs "$(nproc)" --out "$out/team-rotations-s$seed" \
        --force --set controller.steering=team || true
    python3 scripts/suite-table.py "rotations-s$seed=$out/team-rotations-s$seed" | head -1 \
        | tee -a "$out/tables.md"
done

echo
"$swarm" generate --out "$out/fast-scenarios" --seeds 2 --speed 1.0
"$swarm" batch "$out/fast-scenarios" --jobs "$(nproc)" --out "$out/team-fast" --force \
    --set controller.steering=team || true
python3 scripts/suite-table.py "fast=$out/team-fast" | head -3 | tee -a "$out/tables.md"
