#!/usr/bin/env python3
"""What the agents' position estimates alone do to λ7: for a run directory (kept with
`swarm batch --keep-runs` or written by `swarm sim`), λ7 of the true weights at the true
positions and at the agents' estimated positions, against the agents' λ̂7, every few
seconds. Where the λ7 at the estimates matches λ̂7 and not the truth, the error is the
position estimate's, not the eigenvector estimator's. Uses `swarm rigidity` for the
spectrum (the same math as the runtime).

    scripts/lambda7-at-estimates.py RUN_DIR [--every SECONDS] [--swarm PATH]

Reads truth.csv, agents.csv, weights.csv and rigidity.csv; prints one line per sample and
the medians of |λ7(p̂) − λ7| and |λ̂7 − λ7(p̂)| relative to λ7."""
import argparse
import csv
import json
import statistics
import subprocess
from collections import defaultdict
from pathlib import Path


def spectrum(swarm, positions, edges):
    framework = {
        "positions": positions,
        "edges": [[u, v] for u, v, _ in edges],
        "weights": [w for _, _, w in edges],
    }
    out = subprocess.run(
        [swarm, "rigidity", "-"], input=json.dumps(framework), capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout)["lambda7"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--every", type=float, default=3.0, help="seconds between samples")
    parser.add_argument("--swarm", default="target/release/swarm")
    args = parser.parse_args()
    rows = lambda name: list(csv.DictReader(open(args.run / name)))
    agents, truth, rigidity = rows("agents.csv"), rows("truth.csv"), rows("rigidity.csv")
    edges = defaultdict(list)
    for r in rows("weights.csv"):
        edges[r["t_s"]].append((int(r["u"]), int(r["v"]), float(r["w"])))
    n = sum(1 for key in truth[0] if key.endswith("_x_m") and "_ref_" not in key)
    by_time = {r["t_s"]: r for r in rigidity}
    next_t, shift, lag = 2.0, [], []
    print("t_s  lambda7  lambda7_at_estimates  lambda7_hat_median")
    for a, t in zip(agents, truth):
        time = float(a["t_s"])
        if time + 1e-9 < next_t or a["t_s"] not in edges or a["t_s"] not in by_time:
            continue
        next_t = time + args.every
        true_p = [[float(t[f"robot{i}_{c}_m"]) for c in "xyz"] for i in range(n)]
        est_p = [[float(a[f"agent{i}_p{c}_hat_m"]) for c in "xyz"] for i in range(n)]
        l_true = spectrum(args.swarm, true_p, edges[a["t_s"]])
        l_est = spectrum(args.swarm, est_p, edges[a["t_s"]])
        hats = [float(v) for k, v in by_time[a["t_s"]].items() if k.startswith("lambda7_hat_") and v]
        hat = statistics.median(hats)
        print(f"{time:5.1f}  {l_true:.5f}  {l_est:.5f}  {hat:.5f}")
        shift.append(abs(l_est - l_true) / l_true)
        lag.append(abs(hat - l_est) / l_true)
    print(f"median |λ7(p̂) − λ7| / λ7 = {statistics.median(shift):.2e}, "
          f"median |λ̂7 − λ7(p̂)| / λ7 = {statistics.median(lag):.2e}")


if __name__ == "__main__":
    main()
