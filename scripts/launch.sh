#!/usr/bin/env bash
# The main job: a multi-process rigidswarm run (world-sim plus one agent process per
# robot over iceoryx2), the paper's six-quadrotor scenario by default.
#
#   scripts/launch.sh [CONFIG] [swarm launch flags...]
#
# Builds the release binaries (set RIGIDSWARM_NO_BUILD=1 to skip), then hands over to
# `swarm launch` (see `target/release/swarm launch --help`), which resolves the scenario
# once, supervises every process by PID and exits with world-sim's status.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
packages=(-p swarm-cli -p agent -p world-sim)
for arg in "$@"; do
  # A run across hosts needs the bridge (Zenoh: a longer first build).
  case "$arg" in --bridge-listen* | --bridge-connect*) packages+=(-p bridge) ;; esac
done
if [ "${RIGIDSWARM_NO_BUILD:-0}" != 1 ]; then
  echo "launch: building release binaries..." >&2
  (cd "$root" && cargo build --release --quiet "${packages[@]}")
fi
if [ $# -eq 0 ] || [ "${1#-}" != "$1" ]; then
  set -- "$root/configs/paper-six-quadrotors.toml" "$@"
fi
exec "$root/target/release/swarm" launch "$@"
