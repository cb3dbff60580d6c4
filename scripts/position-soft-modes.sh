#!/usr/bin/env bash
# The position estimator's soft modes against the estimate of λ7, by one build of this
# checkout, three ways on every set:
#
#   before    the plain estimator (`--set estimator.position_scaling="uniform"`; with
#             no momentum, main's outputs before the change bit for bit)
#   local     this checkout's defaults: each agent's range term scaled to its links
#   momentum  the local scaling and a heavy-ball momentum of 0.8 on the correction
#             (`--set estimator.position_momentum=0.8`, the gains derived over 1 - β),
#             measured and not kept
#
#   1. two runs kept whole (blob-12-forest-push_teammate-s8, blob-8-forest-east-s2 of the
#      generator's seeds 1-8), and scripts/lambda7-at-estimates.py on each: how much of
#      the λ7 error the position estimate makes;
#   2. the generated suite (`swarm generate` defaults, 192 scenarios, ideal channel), then
#      the generator's seeds 5-8 (192 scenarios the change was not made on), each through
#      scripts/certificate-table.py;
#   3. the default scenario (it gives its position gains: before and local only) and
#      configs/lattice-12.toml (120 s, the closed-loop test's scenario);
#   4. the comms issue's radio (seeds 1-18 of the default scenario and
#      configs/lattice-12.toml): main (uniform there), local, and local with the momentum.
#
# Made docs/results/2026-12-25-position-soft-modes.md.
#
#   scripts/position-soft-modes.sh [OUT_DIR]
#
# OUT_DIR (default runs/position-soft-modes-<UTC time>). About 2 h on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/position-soft-modes-$(date -u +%Y%m%dT%H%M%SZ)}
mkdir -p "$out"
out=$(cd "$out" && pwd)
jobs=$(nproc)
cargo build --release -q -p swarm-cli
swarm=target/release/swarm
plain=(--set 'estimator.position_scaling="uniform"')
momentum=(--set estimator.position_momentum=0.8)

"$swarm" generate --seeds 8 --out "$out/generated-8" > /dev/null
mkdir -p "$out/suite" "$out/unseen" "$out/two"
for seed in 1 2 3 4; do mv "$out/generated-8"/*-s"$seed".toml "$out/suite/"; done
for seed in 5 6 7 8; do mv "$out/generated-8"/*-s"$seed".toml "$out/unseen/"; done
cp "$out/unseen/blob-12-forest-push_teammate-s8.toml" "$out/suite/blob-8-forest-east-s2.toml" \
    "$out/two/"

batch() { # label, scenarios, flags...
    local label=$1 scenarios=$2
    shift 2
    "$swarm" batch "$scenarios" --jobs "$jobs" --out "$out/$label" --force "$@" \
        > "$out/$label.log" || true
}

echo "== Two runs: λ7 at the agents' estimated positions"
batch two-before "$out/two" --keep-runs "${plain[@]}"
batch two-local "$out/two" --keep-runs
batch two-momentum "$out/two" --keep-runs "${momentum[@]}"
for label in two-before two-local two-momentum; do
    for run in "$out/$label"/runs/*/; do
        echo "-- $label $(basename "$run")"
        python3 scripts/lambda7-at-estimates.py "$run" --every 6 --swarm "$swarm"
    done
done
python3 scripts/certificate-table.py "before=$out/two-before" "local=$out/two-local" \
    "momentum=$out/two-momentum"

echo
echo "== The suite"
batch before "$out/suite" "${plain[@]}"
batch local "$out/suite"
batch momentum "$out/suite" "${momentum[@]}"
python3 scripts/certificate-table.py "before=$out/before" "local=$out/local" \
    "momentum=$out/momentum" | tee "$out/tables.md"
for label in before local momentum; do
    grep -v ": sound" "$out/$label.log" | grep -v "^swarm batch\|^suite:\|^suite directory" \
        | sed "s/^/$label: /" || true
done

echo
echo "== Seeds 5-8"
batch unseen-before "$out/unseen" "${plain[@]}"
batch unseen-local "$out/unseen"
batch unseen-momentum "$out/unseen" "${momentum[@]}"
python3 scripts/certificate-table.py "before=$out/unseen-before" "local=$out/unseen-local" \
    "momentum=$out/unseen-momentum" | tee "$out/unseen-tables.md"
for label in unseen-before unseen-local unseen-momentum; do
    grep -v ": sound" "$out/$label.log" | grep -v "^swarm batch\|^unseen:\|^suite directory" \
        | sed "s/^/$label: /" || true
done

echo
echo "== The default scenario and configs/lattice-12.toml"
summary() { # label, summary.json
    python3 - "$2" "$1" <<'EOF'
import json, sys
s = json.load(open(sys.argv[1]))
print(f"{sys.argv[2]}: lambda7 min / lambda_min {s['lambda7_min'] / s['lambda_min']:.3f}, "
      f"oscillation {s['oscillation_median']:.4f} median, {s['oscillation_max']:.4f} max, "
      f"e_lambda rel mean {100 * s['e_lambda_rel_mean']:.4f} %, p95 {100 * s['e_lambda_rel_p95']:.3f} %, "
      f"coverage {100 * s['certificate_coverage']:.2f} %, position error mean {1000 * s['position_error_mean']:.2f} mm")
EOF
}
"$swarm" sim configs/paper-six-quadrotors.toml --out "$out/default-before" --force \
    "${plain[@]}" > /dev/null || true
"$swarm" sim configs/paper-six-quadrotors.toml --out "$out/default-local" --force > /dev/null || true
summary default-before "$out/default-before/summary.json"
summary default-local "$out/default-local/summary.json"
for label in before local momentum; do
    case $label in
        before) flags=("${plain[@]}") ;;
        local) flags=() ;;
        momentum) flags=("${momentum[@]}") ;;
    esac
    "$swarm" sim configs/lattice-12.toml --out "$out/lattice-12-$label" --force "${flags[@]}" \
        > /dev/null || true
    summary "lattice-12 $label" "$out/lattice-12-$label/summary.json"
done

echo "== The radio (seeds 1-18): sound of 18, e_λ rel mean over seeds, seeds not sound"
# main derives the plain estimator on a radio; "local" and "momentum" are what deriving the
# ideal channel's rules there would give (the default scenario gives its gains, so it takes
# the momentum only with gains given for it: the derived 7.5 and 150).
radio=(--set comms.rate_hz=100 --set comms.loss=0.1 --set comms.burst=3 --set comms.delay=0.02
    --set comms.jitter=0.01)
local=(--set 'estimator.position_scaling="local"')
for config in paper-six-quadrotors lattice-12; do
    for label in main local momentum; do
        flags=("${radio[@]}")
        case $label in
            local) flags+=("${local[@]}") ;;
            momentum) flags+=("${local[@]}" "${momentum[@]}") ;;
        esac
        if [[ $label == momentum && $config == paper-six-quadrotors ]]; then
            flags+=(--set estimator.position_gain=7.5 --set estimator.anchor_gain=150)
        fi
        "$swarm" batch "configs/$config.toml" --seeds 1..18 --jobs "$jobs" \
            --out "$out/radio-$config-$label" --force "${flags[@]}" > /dev/null 2>&1 || true
        python3 scripts/seeds-line.py "$out/radio-$config-$label" "$label" "$config"
    done
done
