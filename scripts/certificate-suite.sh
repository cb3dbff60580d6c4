#!/usr/bin/env bash
# The certificate in the controller (docs/results/2026-12-22-certificate.md): the generated
# suite (`swarm generate` defaults) and its operators at 1 m/s (`--seeds 2 --speed 1.0`),
# the barrier law decentralized, each run twice with one build: with the margin alone
# (`controller.certified_margin = false`, `controller.warmup_tolerance = 0`, bit for bit
# the law before the certificate reached the controller) and with the defaults (the
# certified warm-up and margin); with team steering too. Then the tables of
# scripts/suite-table.py and scripts/estimation-table.py.
#
#   scripts/certificate-suite.sh [OUT_DIR]
#
# OUT_DIR (default runs/certificate-<UTC time>). About 70 min on 2 cores (the 192-scenario
# suite ~11 min per variant, the 96 at 1 m/s ~6 min); SUITE_TEAM=0 skips team steering.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/certificate-$(date -u +%Y%m%dT%H%M%SZ)}
cargo build --release -q -p swarm-cli
swarm=target/release/swarm
mkdir -p "$out"
"$swarm" generate --out "$out/scenarios"
"$swarm" generate --out "$out/scenarios-1mps" --seeds 2 --speed 1.0
margin_alone=(--set controller.certified_margin=false --set controller.warmup_tolerance=0)
batch() { # scenarios, label, flags...
    local scenarios=$1 label=$2
    shift 2
    echo "== $label"
    "$swarm" batch "$out/$scenarios" --jobs "$(nproc)" --out "$out/$label" --force "$@" || true
}
batch scenarios margin "${margin_alone[@]}"
batch scenarios certified
batch scenarios-1mps margin-1mps "${margin_alone[@]}"
batch scenarios-1mps certified-1mps
if [ "${SUITE_TEAM:-1}" != 0 ]; then
    batch scenarios team-margin --set controller.steering=team "${margin_alone[@]}"
    batch scenarios team-certified --set controller.steering=team
fi
{
    python3 scripts/suite-table.py "margin=$out/margin" "certified=$out/certified"
    python3 scripts/estimation-table.py "margin=$out/margin" "certified=$out/certified"
    python3 scripts/suite-table.py "margin, 1 m/s=$out/margin-1mps" "certified, 1 m/s=$out/certified-1mps"
    python3 scripts/estimation-table.py "margin, 1 m/s=$out/margin-1mps" "certified, 1 m/s=$out/certified-1mps"
    if [ "${SUITE_TEAM:-1}" != 0 ]; then
        python3 scripts/suite-table.py "team, margin=$out/team-margin" "team, certified=$out/team-certified"
        python3 scripts/estimation-table.py "team, margin=$out/team-margin" "team, certified=$out/team-certified"
    fi
} | tee "$out/tables.md"
