#!/usr/bin/env python3
"""Where the agents' eigenvector estimate v̂ lies, against the true framework: per run
directory, over a window of its logged instants,

- the null fraction ‖P v̂‖ / ‖v̂‖, P the projector onto 𝓡's null space (the six rigid
  motions), which the estimator's projection term is to remove;
- the direction error 1 − (v7·ŵ)², ŵ the unit part of v̂ off the null space, v7 the
  true weakest eigenvector (1: v̂ lies on other modes, as after a crossing it has not
  followed);
- the Rayleigh quotient ŵᵀ𝓡ŵ, the eigenvalue v̂ "is on", against λ7 (5th–95th
  percentiles over the window);
- the agents' median published λ̂7, and e_λ rel, its error.

𝓡 is built from truth.csv's positions and weights.csv's edge weights at each instant
both log (the recorder's truth, never an agent's); v̂ from agents.csv.

    target/python-venv/bin/python scripts/null-fraction.py [--from T0] [--to T1] RUN_DIR ...

(numpy: the venv scripts/test.sh builds.) A line per run."""
import argparse
import csv

import numpy as np


def rigidity_matrix(positions, edges):
    n = len(positions)
    m = np.zeros((3 * n, 3 * n))
    for i, j, w in edges:
        e = positions[i] - positions[j]
        block = w * np.outer(e, e)
        m[3 * i:3 * i + 3, 3 * i:3 * i + 3] += block
        m[3 * j:3 * j + 3, 3 * j:3 * j + 3] += block
        m[3 * i:3 * i + 3, 3 * j:3 * j + 3] -= block
        m[3 * j:3 * j + 3, 3 * i:3 * i + 3] -= block
    return m


def run_figures(run_dir, t0, t1):
    with open(f"{run_dir}/truth.csv") as f:
        truth = {row["t_s"]: row for row in csv.DictReader(f)}
    weights = {}
    with open(f"{run_dir}/weights.csv") as f:
        for row in csv.DictReader(f):
            weights.setdefault(row["t_s"], []).append(
                (int(row["u"]), int(row["v"]), float(row["w"])))
    errors, published = {}, {}
    with open(f"{run_dir}/rigidity.csv") as f:
        for row in csv.DictReader(f):
            errors[row["t_s"]] = row["e_lambda_rel"]
            hats = [float(v) for k, v in row.items() if k.startswith("lambda7_hat_") and v]
            if hats:
                published[row["t_s"]] = float(np.median(hats))
    n = sum(1 for k in next(iter(truth.values())) if k.startswith("robot") and k.endswith("_vx_mps"))
    null_fraction, direction, rayleigh, lambda7, hat, e_rel = [], [], [], [], [], []
    with open(f"{run_dir}/agents.csv") as f:
        for row in csv.DictReader(f):
            t = row["t_s"]
            if not t0 <= float(t) <= t1 or t not in truth or t not in weights:
                continue
            positions = np.array([[float(truth[t][f"robot{i}_{c}_m"]) for c in "xyz"]
                                  for i in range(n)])
            m = rigidity_matrix(positions, weights[t])
            lam, vec = np.linalg.eigh(m)
            v = np.array([float(row[f"agent{i}_v{c}_hat"]) for i in range(n) for c in "xyz"])
            null = vec[:, :6].T @ v
            w = v - vec[:, :6] @ null
            if np.linalg.norm(v) == 0 or np.linalg.norm(w) == 0:
                continue
            null_fraction.append(np.linalg.norm(null) / np.linalg.norm(v))
            direction.append(1.0 - (vec[:, 6] @ w / np.linalg.norm(w)) ** 2)
            rayleigh.append(w @ m @ w / (w @ w))
            lambda7.append(lam[6])
            if errors.get(t):
                e_rel.append(float(errors[t]))
            if t in published:
                hat.append(published[t])
    return null_fraction, direction, rayleigh, lambda7, hat, e_rel


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--from", dest="t0", type=float, default=0.0, help="window start, s")
    parser.add_argument("--to", dest="t1", type=float, default=float("inf"), help="window end, s")
    parser.add_argument("runs", nargs="+", help="run directories")
    args = parser.parse_args()
    print("| run | null fraction: mean, max | direction error: mean, share under 0.05 | "
          "Rayleigh quotient of v̂ | λ7 | published λ̂7 | e_λ rel mean |")
    print("|---|---|---|---|---|---|---|")
    for run in args.runs:
        nf, de, rq, l7, hat, er = run_figures(run, args.t0, args.t1)
        if not nf:
            print(f"| {run} | no logged instant in the window | | | | | |")
            continue
        e = f"{100 * np.mean(er):.2f} %" if er else "–"
        h = f"{np.percentile(hat, 5):.2f}–{np.percentile(hat, 95):.2f}" if hat else "–"
        print(f"| {run.rstrip('/').split('/')[-1]} | {np.mean(nf):.3f}, {np.max(nf):.3f} | "
              f"{np.mean(de):.3f}, {np.mean(np.array(de) < 0.05):.2f} | "
              f"{np.percentile(rq, 5):.2f}–{np.percentile(rq, 95):.2f} | "
              f"{np.percentile(l7, 5):.2f}–{np.percentile(l7, 95):.2f} | {h} | {e} |")


if __name__ == "__main__":
    main()
