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
# sound; then the same before and after on scenarios the choice was not made on (the
# generator's seeds 5-8 of each combination, 192 more); then the comms issue's radio
# (seeds 1-18 of the default scenario and configs/lattice-12.toml) before, held, and held
# with k_I = 0.7 k_P. One build with scripts/patches/integral-ratio.patch (environment switches:
# RS_KI the ratio, RS_NOCLAMP the hold off; neither set, this checkout's outputs); the
# patch is applied to this checkout for that build and taken back, so crates/ must have
# no local changes. Made docs/results/2026-12-24-integral-ratio.md.
#
#   scripts/integral-ratio.sh [OUT_DIR]
#
# OUT_DIR (default runs/integral-ratio-<UTC time>). About 100 min on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/integral-ratio-$(date -u +%Y%m%dT%H%M%SZ)}
mkdir -p "$out"
out=$(cd "$out" && pwd)
jobs=$(nproc)

scripts/patched-swarm.sh scripts/patches/integral-ratio.patch "$out/swarm-env"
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

echo
echo "Seeds 5-8 of every combination:"
"$swarm" generate --seeds 8 --out "$out/generated-8" > /dev/null
mkdir -p "$out/unseen"
for seed in 5 6 7 8; do mv "$out/generated-8"/*-s"$seed".toml "$out/unseen/"; done
for label in before held-0.7; do
    case $label in
        before) environment=(RS_NOCLAMP=1 RS_KI=0.4) ;;
        *) environment=() ;;
    esac
    env "${environment[@]}" "$swarm" batch "$out/unseen" --jobs "$jobs" \
        --out "$out/unseen-$label" --force > "$out/unseen-$label.log" || true
    grep -v ": sound" "$out/unseen-$label.log" | grep -v "^swarm batch\|^suite directory" \
        | sed "s/^/$label: /" || true
done
python3 scripts/certificate-table.py "before=$out/unseen-before" "0.7 held=$out/unseen-held-0.7" \
    | tee "$out/unseen-tables.md"

echo
echo "The radio (seeds 1-18): sound, e_λ rel mean over seeds, seeds not sound"
radio=(--set comms.rate_hz=100 --set comms.loss=0.1 --set comms.burst=3 --set comms.delay=0.02
    --set comms.jitter=0.01)
radio_batch() { # label, config, extra flags (the environment comes from the caller)
    local label=$1 config=$2
    shift 2
    "$swarm" batch "configs/$config.toml" --seeds 1..18 --jobs "$jobs" \
        --out "$out/radio-$label-$config" --force "${radio[@]}" "$@" > /dev/null 2>&1 || true
    python3 scripts/seeds-line.py "$out/radio-$label-$config" "$label" "$config"
}
for config in paper-six-quadrotors lattice-12; do
    RS_NOCLAMP=1 radio_batch before "$config"
    radio_batch held "$config"
done
# The default scenario gives its own k_i (80 = 0.4 k_p); 0.7 of its k_p is 140.
radio_batch held-0.7 paper-six-quadrotors --set consensus.k_i=140
RS_KI=0.7 radio_batch held-0.7 lattice-12
