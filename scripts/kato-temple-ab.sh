#!/usr/bin/env bash
# λ̂7 read at the Kato–Temple end of the Rayleigh quotient's interval
# (scripts/patches/kato-temple-reading.patch, not on main) against this checkout: the
# generated suite (`swarm generate` defaults, 192 scenarios) by both builds side by side,
# the table of scripts/certificate-table.py, then the fixed-framework convergence test
# (crates/agent-pipeline/tests/convergence_rate.rs) with the patch, whose certificate
# check the patch fails. Made docs/results/2026-12-24-kato-temple-reading.md.
#
#   scripts/kato-temple-ab.sh [OUT_DIR]
#
# OUT_DIR (default runs/kato-temple-ab-<UTC time>) gets both builds, the scenarios, both
# suites and tables.md; the patched checkout is a git worktree under it, removed at the
# end, with its own target directory. About 40 min on 2 cores (a second release build).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/kato-temple-ab-$(date -u +%Y%m%dT%H%M%SZ)}
mkdir -p "$out"
out=$(cd "$out" && pwd)
cargo build --release -q -p swarm-cli
cp target/release/swarm "$out/swarm-base"
tree="$out/patched"
git worktree add -q --detach "$tree" HEAD
trap 'git worktree remove --force "$tree"' EXIT
git -C "$tree" apply "$PWD/scripts/patches/kato-temple-reading.patch"
(cd "$tree" && CARGO_TARGET_DIR="$out/target" cargo build --release -q -p swarm-cli)
cp "$out/target/release/swarm" "$out/swarm-kato-temple"
"$out/swarm-base" generate --out "$out/scenarios"
for label in base kato-temple; do
    echo "== $label: the suite"
    "$out/swarm-$label" batch "$out/scenarios" --jobs "$(nproc)" --out "$out/suite-$label" \
        --force > "$out/suite-$label.log" || true
done
python3 scripts/certificate-table.py "base=$out/suite-base" \
    "kato-temple=$out/suite-kato-temple" | tee "$out/tables.md"
echo "== the fixed-framework certificate with the patch (expected to fail at n = 12)"
(cd "$tree" && CARGO_TARGET_DIR="$out/target" cargo test --release -q -p agent-pipeline \
    --test convergence_rate -- --nocapture 2>&1 | grep -E "held at|panicked|test result") \
    | tee -a "$out/tables.md" || true
