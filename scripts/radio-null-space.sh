#!/usr/bin/env bash
# What bounds the power iteration's k2 on a radio (docs/results/2026-12-24-radio-null-space.md):
# configs/lattice-12.toml on a 100 Hz radio with 20 ms delay (h = 30 ms), the first 8 s
# (the warm-up: the team holds still), for k2 from a third of the derived value to the
# validation's bound; for each, where v̂ lies against the true framework over 4-8 s
# (scripts/null-fraction.py). Then the same on the ideal channel at its derived k2; the
# whole 120 s run on the comms issue's radio and on the ideal channel, over 40-120 s; and
# the linear model of the iteration on that radio (scripts/radio-iteration-model.py),
# with the projection exact and read through the consensus as the agents read it.
#
#   scripts/radio-null-space.sh [OUT_DIR]
#
# OUT_DIR (default runs/radio-null-space-<UTC time>). Needs target/python-venv (numpy),
# which scripts/test.sh builds. About 10 min on 2 cores, most of it the model.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/radio-null-space-$(date -u +%Y%m%dT%H%M%SZ)}
python=target/python-venv/bin/python
[ -x "$python" ] || { echo "needs $python with numpy: run scripts/test.sh first" >&2; exit 2; }
cargo build --release -q -p swarm-cli
swarm=$PWD/target/release/swarm
mkdir -p "$out"
radio=(--set comms.rate_hz=100 --set comms.delay=0.02)
runs=()
for k2 in 0.1 0.2 0.3 0.335 0.4; do
    "$swarm" sim configs/lattice-12.toml --duration 8 --out "$out/k2-$k2" --force \
        "${radio[@]}" --set estimator.projected.k2=$k2 >/dev/null
    runs+=("$out/k2-$k2")
done
"$swarm" sim configs/lattice-12.toml --duration 8 --out "$out/ideal" --force >/dev/null
runs+=("$out/ideal")
"$python" scripts/null-fraction.py --from 4 --to 8 "${runs[@]}" | tee "$out/null-fraction.md"
echo
"$swarm" sim configs/lattice-12.toml --out "$out/radio-120s" --force \
    --set comms.rate_hz=100 --set comms.loss=0.1 --set comms.burst=3 \
    --set comms.delay=0.02 --set comms.jitter=0.01 >/dev/null
"$swarm" sim configs/lattice-12.toml --out "$out/ideal-120s" --force >/dev/null
"$python" scripts/null-fraction.py --from 40 "$out/radio-120s" "$out/ideal-120s" \
    | tee "$out/null-fraction-120s.md"
echo
"$python" scripts/radio-iteration-model.py | tee "$out/model.md"
