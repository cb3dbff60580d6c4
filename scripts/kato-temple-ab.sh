#!/usr/bin/env bash
# λ̂7 read at the Kato–Temple end of the Rayleigh quotient's interval
# (scripts/patches/kato-temple-reading.patch, not on main) against this checkout: a git
# worktree with the patch runs scripts/estimation-ab.sh with this checkout's `swarm` as the
# base (the generated suite, the default scenario, and the default scenario and
# configs/lattice-12.toml on the radio over seeds 1-18), then the closed-loop radio test,
# which the patch fails. Made docs/results/2026-12-24-kato-temple-reading.md.
#
#   scripts/kato-temple-ab.sh [OUT_DIR]
#
# OUT_DIR (default runs/kato-temple-ab-<UTC time>) gets the base build, the comparison
# (ab/, with tables.md) and the patched build's own target directory; the worktree is
# removed at the end. About 50 min on 2 cores (a second release build). The radio runs
# take about 8 GB.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/kato-temple-ab-$(date -u +%Y%m%dT%H%M%SZ)}
mkdir -p "$out/target"
out=$(cd "$out" && pwd)
cargo build --release -q -p swarm-cli
cp target/release/swarm "$out/swarm-base"
tree="$out/patched"
git worktree add -q --detach "$tree" HEAD
trap 'git worktree remove --force "$tree"' EXIT
git -C "$tree" apply "$PWD/scripts/patches/kato-temple-reading.patch"
# Its own target directory, so that this checkout's build is left as it is.
ln -s "$out/target" "$tree/target"
(cd "$tree" && scripts/estimation-ab.sh "$out/swarm-base" "$out/ab")
echo "== the closed-loop radio test with the patch (expected to fail)"
(cd "$tree" && cargo test --release -q -p sim --test closed_loop \
    the_default_scenario_and_a_lattice_hold_over_a_lossy_delayed_radio 2>&1 \
    | grep -E "panicked|held on|test result") | tee -a "$out/ab/tables.md" || true
