#!/usr/bin/env bash
# Where the radio breaks the pipeline (docs/results/2026-12-22-radio.md): the default
# scenario and configs/lattice-12.toml, each over broadcast rate (1000, 200, 100, 50,
# 20 Hz) x loss (0, 10, 30 %, in bursts of 3) x delay (0, 20, 50 ms, with half of it as
# jitter), in one process (`swarm sim`, the same numbers as lockstep processes); then
# the table (sweep.csv, sweep.md) and the figure (sweep.svg) of scripts/radio-figure.py;
# then the generated suite's 6- and 12-robot scenarios on one radio, against the ideal
# channel (scripts/suite-table.py).
#
#   scripts/radio-sweep.sh [OUT_DIR]
#
# OUT_DIR (default runs/radio-<UTC time>). About 7 min on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/radio-$(date -u +%Y%m%dT%H%M%SZ)}
cargo build --release -q -p swarm-cli
swarm=$PWD/target/release/swarm
mkdir -p "$out"
jobs=()
for config in configs/paper-six-quadrotors.toml configs/lattice-12.toml; do
    for rate in 1000 200 100 50 20; do
        for loss in 0 0.1 0.3; do
            for delay in 0 0.02 0.05; do
                jobs+=("$config $rate $loss $delay")
            done
        done
    done
done
run_one() { # config rate loss delay
    local config=$1 rate=$2 loss=$3 delay=$4
    local name
    name=$(basename "$config" .toml)-r$rate-l$loss-d$delay
    local burst=1
    [ "$loss" != 0 ] && burst=3
    local jitter
    jitter=$(python3 -c "print($delay / 2)")
    "$SWARM" sim "$config" --out "$OUT/runs/$name" --force \
        --set comms.rate_hz="$rate" --set comms.loss="$loss" --set comms.burst="$burst" \
        --set comms.delay="$delay" --set comms.jitter="$jitter" >/dev/null 2>&1 || true
    echo "$name"
}
export -f run_one
export SWARM=$swarm OUT=$out
printf '%s\n' "${jobs[@]}" | xargs -P "$(nproc)" -L 1 bash -c 'run_one "$@"' _ >/dev/null
python3 scripts/radio-figure.py "$out"
# Beyond the two scenarios: the generated suite's 6- and 12-robot scenarios (`swarm
# generate` defaults) on the comms issue's radio, against the ideal channel.
"$swarm" generate --out "$out/suite-all" >/dev/null
mkdir -p "$out/suite"
cp "$out"/suite-all/*-6-*.toml "$out"/suite-all/*-12-*.toml "$out/suite/"
"$swarm" batch "$out/suite" --jobs "$(nproc)" --out "$out/suite-ideal" --force >/dev/null || true
"$swarm" batch "$out/suite" --jobs "$(nproc)" --out "$out/suite-radio" --force \
    --set comms.rate_hz=100 --set comms.loss=0.1 --set comms.burst=3 \
    --set comms.delay=0.02 --set comms.jitter=0.01 >/dev/null || true
python3 scripts/suite-table.py "ideal=$out/suite-ideal" "radio=$out/suite-radio"
