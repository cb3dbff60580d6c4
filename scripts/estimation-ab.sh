#!/usr/bin/env bash
# The estimate and its certificate against another build's `swarm`: the generated suite
# (`swarm generate` defaults, 192 scenarios), the default scenario on the ideal channel,
# and the default scenario and configs/lattice-12.toml on the comms issue's radio over
# seeds 1-18 (the radio's soundness leans on the certificate: without it in the controller
# every one of those runs loses rigidity), each by this checkout's `swarm` and by
# BASE_SWARM (a `swarm` built from another commit) side by side; then the tables of
# scripts/certificate-table.py. Made docs/results/2026-12-24-certificate-residual.md,
# docs/results/2026-12-24-lower-reading.md, docs/results/2026-12-24-wire-rounding.md and
# docs/results/2026-12-24-interval-reading-ideal.md.
#
#   scripts/estimation-ab.sh BASE_SWARM [OUT_DIR]
#
# OUT_DIR (default runs/estimation-ab-<UTC time>). About 35 min on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
base=${1:?usage: scripts/estimation-ab.sh BASE_SWARM [OUT_DIR]}
out=${2:-runs/estimation-ab-$(date -u +%Y%m%dT%H%M%SZ)}
cargo build --release -q -p swarm-cli
mkdir -p "$out"
cp "$base" "$out/swarm-base"
cp target/release/swarm "$out/swarm-new"
"$out/swarm-new" generate --out "$out/scenarios"
radio=(--set comms.rate_hz=100 --set comms.loss=0.1 --set comms.burst=3
    --set comms.delay=0.02 --set comms.jitter=0.01)
for label in base new; do
    swarm="$out/swarm-$label"
    echo "== $label: the suite"
    "$swarm" batch "$out/scenarios" --jobs "$(nproc)" --out "$out/suite-$label" --force \
        > "$out/suite-$label.log" || true
    "$swarm" sim configs/paper-six-quadrotors.toml --out "$out/default-$label/ideal" --force \
        > /dev/null || true
    for config in paper-six-quadrotors lattice-12; do
        echo "== $label: $config on the radio"
        for seed in $(seq 1 18); do
            "$swarm" sim "configs/$config.toml" --seed "$seed" "${radio[@]}" --force \
                --out "$out/radio-$config-$label/s$seed" > /dev/null 2>&1 &
            if (( seed % $(nproc) == 0 )); then wait; fi
        done
        wait
    done
done
{
    python3 scripts/certificate-table.py "base=$out/suite-base" "new=$out/suite-new"
    echo
    python3 scripts/certificate-table.py --runs "base=$out/default-base" "new=$out/default-new"
    for config in paper-six-quadrotors lattice-12; do
        echo
        echo "$config on the radio, seeds 1-18:"
        echo
        python3 scripts/certificate-table.py --runs "base=$out/radio-$config-base" \
            "new=$out/radio-$config-new"
    done
} | tee "$out/tables.md"
