#!/usr/bin/env bash
# In-process cost per simulated second against team size, side by side in one run: the
# default scenario (6 robots) and configs/lattice-{12,24,48}.toml, each `swarm sim` for
# DURATION simulated seconds (default 20) with the default logging (50 Hz, every file and
# figure), in turn on this machine. Prints per team: sensed links (mean edges of
# rigidity.csv), wall seconds per simulated second (the loop's, summary.json's wall_s),
# real-time factor, and the growth of cost and of links against the six-robot team; the
# last column, cost growth over link growth, is <= 1 when the cost grows no faster than
# the links. Then configs/forest-24.toml, lattice-24 with 100 more pillars far from its
# path, and its cost against lattice-24's: the price of obstacles that no link comes near.
# Usage: scripts/bench-scale.sh [DURATION]
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
duration=${1:-20}
cargo build --release --quiet -p swarm-cli
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg); $duration s simulated per team"
for config in paper-six-quadrotors lattice-12 lattice-24 lattice-48 forest-24; do
  target/release/swarm sim "configs/$config.toml" --duration "$duration" --out "$tmp/$config" > /dev/null 2>&1 || true
done
python3 - "$tmp" << 'PY'
import csv, json, sys
from pathlib import Path
tmp = Path(sys.argv[1])
rows = []
for config in ["paper-six-quadrotors", "lattice-12", "lattice-24", "lattice-48", "forest-24"]:
    run = tmp / config
    summary = json.loads((run / "summary.json").read_text())
    with open(run / "rigidity.csv", newline="") as f:
        edges = [float(r["edges"]) for r in csv.DictReader(f)]
    cost = summary["wall_s"] / summary["duration_s"]
    rows.append((config, sum(edges) / len(edges), cost, summary["realtime_factor"], summary["exit_reason"]))
base_links, base_cost = rows[0][1], rows[0][2]
print(f"{'scenario':24} {'links':>7} {'wall s / sim s':>15} {'x real time':>12} {'cost x':>7} {'links x':>8} {'cost x / links x':>17}")
for config, links, cost, rt, reason in rows:
    print(f"{config:24} {links:7.1f} {cost:15.4f} {rt:12.1f} {cost / base_cost:7.2f} {links / base_links:8.2f} {(cost / base_cost) / (links / base_links):17.2f}  {reason}")
print(f"forest-24 (103 pillars) against lattice-24 (3): cost x {rows[4][2] / rows[2][2]:.2f}")
PY
