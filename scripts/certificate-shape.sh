#!/usr/bin/env bash
# Where the certificate's looseness comes from, and what scaling or reshaping it gives:
#
# 1. the generated suite (`swarm generate` defaults, 192 scenarios) with this checkout's
#    `swarm`, every run's rigidity.csv kept, through scripts/certificate-shape.py (today's
#    bound, the best single factor for the suite, the best factor per run);
# 2. the certificate's parts at the median agent-instant of one small, settled run
#    (ring-6-forest-dive-s1), with the wire as it is and with the Rayleigh and v̂∘v̂
#    channels in f32, through scripts/certificate-parts.py;
# 3. the suite again with those channels in f32 and no term for θ's rounding, then with
#    the certificate's factor of 2 dropped, then that replaced by the neighbours'
#    disagreement, then that with the f32 channels, through scripts/certificate-table.py;
# 4. today's bound (the kept runs of 1) scaled to each changed bound's coverage, to set
#    them side by side.
#
# 2 and 3 use a build with scripts/patches/certificate-parts.patch (environment switches,
# none set: main's outputs, which the script checks on one run). The patch is applied to
# this checkout for that build and taken back; crates/ must have no local changes.
# Made docs/results/2026-12-24-certificate-shape.md.
#
#   scripts/certificate-shape.sh [OUT_DIR]
#
# OUT_DIR (default runs/certificate-shape-<UTC time>). About 40 min on 2 cores; the kept
# runs of one team size take up to 7 GB at a time (the script keeps only what the
# analysis reads).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/certificate-shape-$(date -u +%Y%m%dT%H%M%SZ)}
mkdir -p "$out"
out=$(cd "$out" && pwd)
jobs=$(nproc)

scripts/patched-swarm.sh scripts/patches/certificate-parts.patch "$out/swarm-parts"
cp target/release/swarm "$out/swarm-main"
main="$out/swarm-main"
parts="$out/swarm-parts"

"$main" generate --out "$out/scenarios" > /dev/null

echo "== 1. the suite, runs kept"
for size in $(ls "$out/scenarios" | cut -d- -f2 | sort -un); do
    mkdir -p "$out/by-size/$size"
    cp "$out/scenarios"/*-"$size"-*.toml "$out/by-size/$size/"
    "$main" batch "$out/by-size/$size" --jobs "$jobs" --keep-runs --out "$out/kept/$size" \
        --force > "$out/kept-$size.log" || true
    # What certificate-shape.py reads: the rest is a few GB per team size.
    find "$out/kept/$size/runs" -type f ! -name rigidity.csv ! -name config.toml \
        ! -name summary.json ! -name meta.json -delete
done
mkdir -p "$out/suite-main/runs"
mv "$out"/kept/*/runs/* "$out/suite-main/runs/"
# One suite's rows, for certificate-table.py.
python3 - "$out/suite-main/suite_summary.json" "$out"/kept/*/suite_summary.json <<'EOF'
import json, sys
rows = [r for p in sys.argv[2:] for r in json.load(open(p))["rows"]]
json.dump({"rows": rows}, open(sys.argv[1], "w"))
EOF
python3 scripts/certificate-shape.py "$out/suite-main" | tee "$out/shape.md"

echo "== 2. the parts of one run"
scenario="$out/scenarios/ring-6-forest-dive-s1.toml"
"$main" sim "$scenario" --out "$out/parts/main" --force > /dev/null
"$parts" sim "$scenario" --out "$out/parts/patched" --force > /dev/null
python3 - "$out/parts/main/summary.json" "$out/parts/patched/summary.json" <<'EOF'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:])
for s in (a, b):
    for key in ("wall_s", "realtime_factor"):
        s.pop(key)
if a != b:
    sys.exit("the patched build without its variables is not main's")
print("the patched build without its variables: main's summary")
EOF
RS_DUMP=1 "$parts" sim "$scenario" --out "$out/parts/f16" --force > /dev/null 2> "$out/parts/f16.txt"
RS_DUMP=1 RS_WIDE=rv RS_CARRIED=0 "$parts" sim "$scenario" --out "$out/parts/f32" --force \
    > /dev/null 2> "$out/parts/f32.txt"
{
    echo "ring-6-forest-dive-s1, the wire as it is:"
    echo
    python3 scripts/certificate-parts.py "$out/parts/f16" "$out/parts/f16.txt"
    echo
    echo "the same, the Rayleigh and v̂∘v̂ channels in f32 and no term for θ's rounding:"
    echo
    python3 scripts/certificate-parts.py "$out/parts/f32" "$out/parts/f32.txt"
} | tee "$out/parts.md"

echo "== 3. the suite, the certificate changed"
variant() {
    local label=$1
    shift
    env "$@" "$parts" batch "$out/scenarios" --jobs "$jobs" --out "$out/suite-$label" --force \
        > "$out/suite-$label.log" || true
}
variant f32 RS_WIDE=rv RS_CARRIED=0
variant margin-1 RS_MARGIN=1
variant spread RS_MARGIN=1 RS_SPREAD=1
variant spread-f32 RS_MARGIN=1 RS_SPREAD=1 RS_WIDE=rv RS_CARRIED=0
python3 scripts/certificate-table.py "main=$out/suite-main" "f32=$out/suite-f32" \
    "margin-1=$out/suite-margin-1" "spread=$out/suite-spread" \
    "spread-f32=$out/suite-spread-f32" | tee "$out/variants.md"

echo "== 4. today's bound scaled to each changed bound's coverage (weighted by n)"
coverages=$(python3 - "$out" <<'EOF'
import json, sys
for label in ("f32", "margin-1", "spread", "spread-f32"):
    rows = json.load(open(f"{sys.argv[1]}/suite-{label}/suite_summary.json"))["rows"]
    share = sum(r["certificate_coverage"] * r["n"] for r in rows) / sum(r["n"] for r in rows)
    print(f"{100 * share:.2f}")
EOF
)
# shellcheck disable=SC2086 # one argument per coverage
python3 scripts/certificate-shape.py "$out/suite-main" --at $coverages | tee "$out/scaled.md"
