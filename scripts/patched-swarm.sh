#!/usr/bin/env bash
# Builds `swarm` with a diagnostic patch applied to this checkout, copies it to DEST, takes
# the patch back and builds this checkout again (target/release/swarm is then its own).
# The experiment scripts' env-gated builds (scripts/patches/) go through here; crates/
# must have no local changes, since the patch is applied in place.
#
#   scripts/patched-swarm.sh PATCH DEST
set -euo pipefail
cd "$(dirname "$0")/.."
patch=${1:?usage: scripts/patched-swarm.sh PATCH DEST}
dest=${2:?usage: scripts/patched-swarm.sh PATCH DEST}
if ! git diff --quiet -- crates; then
    echo "crates/ has local changes; the patch is applied to this checkout and taken back" >&2
    exit 2
fi
git apply "$patch"
trap 'git apply -R "$patch"' EXIT
cargo build --release -q -p swarm-cli
cp target/release/swarm "$dest"
git apply -R "$patch"
trap - EXIT
cargo build --release -q -p swarm-cli
