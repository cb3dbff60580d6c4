#!/usr/bin/env bash
# The consensus's integral gain against the estimate, on the generated suite (`swarm
# generate` defaults, 192 scenarios, ideal channel), and the hold on the null-space
# projection that lets the larger gain start:
#
#   before      k_I = 0.4 k_P, the projection unheld (main before the change)
#   0.7 unheld  k_I = 0.7 k_P, unheld
#   0.55 unheld k_I = 0.55 k_P, unheld
#   0.4 held    k_I = 0.4 k_P, the projection held to ‖v̂‖
#   0.7 held    this checkout's defaults
#
# then scripts/certificate-table.py over the five suites and the runs that did not end
# sound. One build with scripts/patches/integral-ratio.patch (environment switches:
# RS_KI the ratio, RS_NOCLAMP the hold off; neither set, this checkout's outputs); the
# patch is applied to this checkout for that build and taken back, so crates/ must have
# no local changes. Made docs/results/2026-12-24-integral-ratio.md.
#
#   scripts/integral-ratio.sh [OUT_DIR]
#
# OUT_DIR (default runs/integral-ratio-<UTC time>). About 65 min on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/integral-ratio-$(date -u +%Y%m%dT%H%M%SZ)}
patch=scripts/patches/integral-ratio.patch
if ! git diff --quiet -- crates; then
    echo "crates/ has local changes; the patch is applied to this checkout and taken back" >&2
    exit 2
fi
mkdir -p "$out"
out=$(cd "$out" && pwd)
jobs=$(nproc)

git apply "$patch"
trap 'git apply -R "$patch"' EXIT
cargo build --release -q -p swarm-cli
cp target/release/swarm "$out/swarm-env"
git apply -R "$patch"
trap - EXIT
cargo build --release -q -p swarm-cli
swarm="$out/swarm-env"

"$swarm" generate --out "$out/scenarios" > /dev/null
suite() { # label, environment...
    local label=$1
    shift
    env "$@" "$swarm" batch "$out/scenarios" --jobs "$jobs" --out "$out/$label" --force \
        > "$out/$label.log" || true
}
suite before RS_NOCLAMP=1 RS_KI=0.4
suite unheld-0.7 RS_NOCLAMP=1 RS_KI=0.7
suite unheld-0.55 RS_NOCLAMP=1 RS_KI=0.55
suite held-0.4 RS_KI=0.4
suite held-0.7
python3 scripts/certificate-table.py "before=$out/before" "0.7 unheld=$out/unheld-0.7" \
    "0.55 unheld=$out/unheld-0.55" "0.4 held=$out/held-0.4" "0.7 held=$out/held-0.7" \
    | tee "$out/tables.md"
echo
echo "Runs that did not end sound:"
for label in before unheld-0.7 unheld-0.55 held-0.4 held-0.7; do
    grep -v ": sound" "$out/$label.log" | grep -v "^swarm batch\|^scenarios:\|^suite directory" \
        | sed "s/^/$label: /" || true
done
