#!/usr/bin/env bash
# The barrier law's soft minimum over two eigenvalues (λ7, λ8: what the agents estimate)
# against three (λ7, λ8, λ9), both with the oracle, and the decentralized run beside them,
# all with team steering, on the generated suite's teams of up to 12 robots (the oracle's
# central eigendecomposition makes the larger teams slow); then the tables of
# scripts/suite-table.py and the scenarios whose oscillation median is over 0.05.
#
#   scripts/cluster-oracle.sh [OUT_DIR]
#
# OUT_DIR (default runs/cluster-oracle-<UTC time>) gets scenarios/, decentralized/, two/
# and three/. About 15 min on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/cluster-oracle-$(date -u +%Y%m%dT%H%M%SZ)}
cargo build --release -q -p swarm-cli
swarm=target/release/swarm
mkdir -p "$out/all"
"$swarm" generate --out "$out/all" > /dev/null
mkdir -p "$out/scenarios"
for f in "$out"/all/*.toml; do
    case "$(basename "$f")" in
        *-6-* | *-8-* | *-12-*) mv "$f" "$out/scenarios/" ;;
    esac
done
rm -rf "$out/all"
"$swarm" batch "$out/scenarios" --jobs "$(nproc)" --out "$out/decentralized" --force \
    --set controller.steering=team || true
for size in 2 3; do
    label=$([ "$size" = 2 ] && echo two || echo three)
    "$swarm" batch "$out/scenarios" --jobs "$(nproc)" --out "$out/$label" --force \
        --set controller.steering=team --set estimator.mode=oracle \
        --set controller.cluster_size="$size" || true
done
python3 scripts/suite-table.py "decentralized=$out/decentralized" "two=$out/two" \
    "three=$out/three" | tee "$out/tables.md"
echo
echo "Oscillation median over 0.05:"
for dir in "$out/decentralized" "$out/two" "$out/three"; do
    python3 - "$dir" <<'PY'
import json, sys
rows = json.load(open(f"{sys.argv[1]}/suite_summary.json"))["rows"]
high = sorted((r["name"], r["oscillation_median"]) for r in rows if (r.get("oscillation_median") or 0) > 0.05)
print(f"- {sys.argv[1]}: {len(high)}: " + ", ".join(f"{n} {o:.3f}" for n, o in high))
PY
done | tee -a "$out/tables.md"
