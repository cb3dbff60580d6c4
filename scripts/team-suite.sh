#!/usr/bin/env bash
# Team steering on the generated suite: every scenario of `swarm generate` (its defaults)
# with controller.steering = "team", the barrier law, decentralized; then the tables of
# scripts/suite-table.py and the scenarios whose oscillation median is over 0.05.
#
#   scripts/team-suite.sh [OUT_DIR] [LABEL=SUITE_DIR ...]
#
# OUT_DIR (default runs/team-suite-<UTC time>) gets scenarios/ and team/. Earlier suite
# directories given as LABEL=DIR (this script's team/ of another build, say) are tabled
# beside it. About 10 min on 2 cores.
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
