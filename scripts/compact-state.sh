#!/usr/bin/env bash
# What a layout of the state on the wire costs the estimate (docs/results/2026-12-22-
# compact-state.md, 2026-12-23-wire-256.md): the default scenario, configs/lattice-12.toml
# and configs/lattice-48.toml on the ideal channel, also with team steering, the first two
# on the comms issue's radio over seeds 1-6, and a generated suite (6, 8, 12, 20 and 48
# robots, every motion, one seed), each run by this checkout's `swarm` and, given
# BASE_SWARM (a `swarm` binary built from another commit), by that one too, side by side.
#
#   scripts/compact-state.sh [OUT_DIR] [BASE_SWARM]
#
# OUT_DIR (default runs/compact-<UTC time>). About 9 min on 2 cores with a base.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/compact-$(date -u +%Y%m%dT%H%M%SZ)}
base=${2:-}
cargo build --release -q -p swarm-cli
mkdir -p "$out"
cp target/release/swarm "$out/swarm-new"
binaries=(new)
if [ -n "$base" ]; then
    cp "$base" "$out/swarm-base"
    binaries=(base new)
fi
jobs=()
for config in paper-six-quadrotors lattice-12 lattice-48; do
    jobs+=("$config ideal 1" "$config team 1")
done
for config in paper-six-quadrotors lattice-12; do
    for seed in 1 2 3 4 5 6; do
        jobs+=("$config radio $seed")
    done
done
run_one() { # binary config channel seed
    local bin=$1 config=$2 channel=$3 seed=$4
    local args=()
    [ "$channel" = radio ] && args=(--set comms.rate_hz=100 --set comms.loss=0.1
        --set comms.burst=3 --set comms.delay=0.02 --set comms.jitter=0.01)
    [ "$channel" = team ] && args=(--set 'controller.steering="team"')
    "$OUT/swarm-$bin" sim "configs/$config.toml" --seed "$seed" --force \
        --out "$OUT/runs/$bin/$config-$channel-s$seed" "${args[@]}" >/dev/null 2>&1 || true
}
export -f run_one
export OUT=$out
for bin in "${binaries[@]}"; do
    printf "$bin %s\n" "${jobs[@]}"
done | xargs -P "$(nproc)" -L 1 bash -c 'run_one "$@"' _
"$out/swarm-new" generate --out "$out/suite" --sizes 6,8,12,20,48 --seeds 1 >/dev/null
for bin in "${binaries[@]}"; do
    "$out/swarm-$bin" batch "$out/suite" --jobs "$(nproc)" --out "$out/suite-$bin" \
        --force >/dev/null || true
done
python3 - "$out" "${binaries[@]}" <<'PY'
import json, os, sys
out, bins = sys.argv[1], sys.argv[2:]
print("| run | " + " | ".join(f"{b}: λ7 min/λmin, e_λ mean, osc., bytes" for b in bins) + " |")
print("|---|" + "---|" * len(bins))
names = sorted(os.listdir(f"{out}/runs/{bins[-1]}"))
for name in names:
    cells = []
    for b in bins:
        try:
            s = json.load(open(f"{out}/runs/{b}/{name}/summary.json"))
        except OSError:
            cells.append("—")
            continue
        sound = "" if not s["failures"] else " (" + ", ".join(
            f if isinstance(f, str) else next(iter(f)) for f in s["failures"]) + ")"
        cells.append(f"{s['lambda7_min'] / s['lambda_min']:.3f}{sound}, "
                     f"{100 * s['e_lambda_rel_mean']:.2f} %, {s['oscillation_median']:.4f}, "
                     f"{s.get('state_message_bytes', '—')}")
    print(f"| {name} | " + " | ".join(cells) + " |")
PY
python3 - "$out" "${binaries[@]}" <<'PY'
import json, statistics, sys
out, bins = sys.argv[1], sys.argv[2:]
print()
print("| suite | sound | e_λ rel mean: median, max | e_λ ≤ 2 % |")
print("|---|---|---|---|")
for b in bins:
    rows = json.load(open(f"{out}/suite-{b}/suite_summary.json"))["rows"]
    e = [r["e_lambda_rel_mean"] for r in rows if r.get("e_lambda_rel_mean") is not None]
    sound = sum(r["status"] == "sound" for r in rows)
    print(f"| {b} | {sound} of {len(rows)} | {100 * statistics.median(e):.3f} %, "
          f"{100 * max(e):.2f} % | {sum(x <= 0.02 for x in e)} |")
print()
PY
python3 scripts/suite-table.py $(for b in "${binaries[@]}"; do echo "$b=$out/suite-$b"; done)
