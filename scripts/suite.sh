#!/usr/bin/env bash
# The safety suite: generate the scenario families (swarm generate), run them with the
# barrier law and the paper's law, each decentralized (projected estimate) and with the
# oracle, and print the docs' tables (scripts/suite-table.py; the barrier law's
# estimation tables, decentralized, with scripts/estimation-table.py).
#
#   scripts/suite.sh [OUT_DIR] [swarm generate flags...]
#
# OUT_DIR (default runs/suite-<UTC time>) gets scenarios/ and one suite directory per
# law and estimate. The oracle recomputes the whole spectrum every agent tick: at 48
# robots that is ~0.35x real time, so the four suites take about 2 h 20 min on 2 cores
# (the decentralized barrier suite alone ~7 min). Skip the oracle with SUITE_ORACLE=0,
# the paper's law with SUITE_PAPER=0.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/suite-$(date -u +%Y%m%dT%H%M%SZ)}
shift || true
cargo build --release -q -p swarm-cli
swarm=target/release/swarm
mkdir -p "$out"
"$swarm" generate --out "$out/scenarios" "$@"
jobs=$(nproc)
labels=()
run() { # label, overrides...
    local label=$1
    shift
    local sets=()
    for s in "$@"; do sets+=(--set "$s"); done
    echo "== $label"
    "$swarm" batch "$out/scenarios" --jobs "$jobs" --out "$out/$label" --force "${sets[@]}" || true
    labels+=("$label=$out/$label")
}
run barrier-projected
[ "${SUITE_ORACLE:-1}" = 0 ] || run barrier-oracle estimator.mode=oracle
if [ "${SUITE_PAPER:-1}" != 0 ]; then
    run paper-projected controller.law=gradient
    [ "${SUITE_ORACLE:-1}" = 0 ] || run paper-oracle controller.law=gradient estimator.mode=oracle
fi
python3 scripts/suite-table.py "${labels[@]}" | tee "$out/tables.md"
python3 scripts/estimation-table.py "${labels[0]}" | tee "$out/estimation.md"
