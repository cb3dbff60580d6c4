#!/usr/bin/env python3
"""How far the certificate's looseness comes from its scale, and how far from its shape,
over a suite run with `swarm batch --keep-runs` (each run's rigidity.csv).

The certificate has two aims: it covers the error (`|λ̂7 − λ7| ≤ b`) at >= 99 % of the
suite's agent-instants, and its median looseness (the median over runs of each run's
median `b / |λ̂7 − λ7|`, and also read over the suite's agent-instants pooled) is at most
3. Scaling every bound by one factor moves both, so the question is what the best factor
gives:

- today: the bounds as logged;
- one factor for the suite: the largest that keeps the suite's coverage at 99 % (the
  pooled 1st percentile of `b / error`), applied to every run's median;
- one factor per run, chosen knowing the truth: each run's bound scaled to hold at
  exactly 99 % of its own agent-instants, so that its looseness is its own median over
  its 1st percentile of `b / error`. No bound of today's shape, however scaled, does
  better in that run.

The agent-instants are those `swarm` counts (`rundir::metrics`): after the warm-up
(`controller.warmup`), λ7 above 1e-6, the agent's λ̂7 and bound logged; the looseness
leaves out errors under 1e-9 of λ7. The coverage recomputed here is checked against
each run's summary.json.

With `--at P [P ...]`, also today's bound scaled to cover P % of the suite's
agent-instants, for each P (to set beside a changed bound of that coverage).

    scripts/certificate-shape.py SUITE_DIR [--at P ...]"""
import csv
import glob
import json
import math
import os
import statistics
import sys
import tomllib

RIGID_LAMBDA7_FLOOR = 1e-6
CERTIFIED_ERROR_FLOOR = 1e-9
COVERAGE_AIM = 0.99


def quantile(sorted_values, q):
    """Linear interpolation between closest ranks (numpy's default)."""
    if not sorted_values:
        return math.nan
    pos = q * (len(sorted_values) - 1)
    lo = math.floor(pos)
    hi = min(lo + 1, len(sorted_values) - 1)
    return sorted_values[lo] + (pos - lo) * (sorted_values[hi] - sorted_values[lo])


def run_pairs(run_dir):
    """(every, ratios): `b / error` at every agent-instant (infinite without an error:
    held at any factor), and where the error is above the floor."""
    with open(f"{run_dir}/config.toml", "rb") as f:
        warmup = tomllib.load(f)["controller"]["warmup"]
    every, ratios = [], []
    with open(f"{run_dir}/rigidity.csv") as f:
        reader = csv.DictReader(f)
        n = sum(1 for k in reader.fieldnames if k.startswith("lambda7_hat_"))
        for row in reader:
            lambda7 = float(row["lambda7"])
            if float(row["t_s"]) < warmup or not lambda7 > RIGID_LAMBDA7_FLOOR:
                continue
            for i in range(n):
                cells = row[f"lambda7_hat_{i}"], row[f"lambda7_bound_{i}"]
                if "" in cells:
                    continue
                estimate, bound = map(float, cells)
                if math.isnan(estimate) or math.isnan(bound):
                    continue
                error = abs(estimate - lambda7)
                every.append(bound / error if error > 0.0 else math.inf)
                if error > CERTIFIED_ERROR_FLOOR * lambda7 and math.isfinite(bound):
                    ratios.append(bound / error)
    return sorted(every), sorted(ratios)


def main(suite_dir, *args):
    at = [float(a) / 100.0 for a in args[1:]] if args[:1] == ("--at",) else []
    runs, errors = [], []
    for summary_path in sorted(glob.glob(f"{suite_dir}/runs/*/summary.json")):
        run_dir = os.path.dirname(summary_path)
        with open(summary_path) as f:
            summary = json.load(f)
        every, ratios = run_pairs(run_dir)
        if not every:
            continue
        coverage = sum(r >= 1.0 for r in every) / len(every)
        logged = summary["certificate_coverage"]
        if abs(coverage - logged) > 1e-9:
            sys.exit(f"{run_dir}: coverage {coverage} recomputed, {logged} in summary.json")
        runs.append((os.path.basename(run_dir), every, ratios))
        errors.append(summary["e_lambda_rel_mean"])
    # A bound divided by s holds where b / error >= s: the largest s that leaves 1 % of
    # the agent-instants uncovered is their 1st percentile of b / error.
    pooled = sorted(r for _, every, _ in runs for r in every)
    instants = len(pooled)
    suite_factor = pooled[int((1.0 - COVERAGE_AIM) * instants)]
    today = [quantile(r, 0.5) for _, _, r in runs]
    shape = [quantile(r, 0.5) / quantile(e, 1.0 - COVERAGE_AIM) for _, e, r in runs]
    suite_scaled = [m / suite_factor for m in today]
    held = sum(r >= 1.0 for r in pooled) / instants
    # The same, over the suite's agent-instants pooled (weighted by team size).
    looseness = sorted(r for _, _, ratios in runs for r in ratios)
    own_factor = sorted(
        r / quantile(e, 1.0 - COVERAGE_AIM) for _, e, ratios in runs for r in ratios
    )
    pooled_today = quantile(looseness, 0.5)
    print(f"{len(runs)} runs, {instants} agent-instants\n")
    print(
        "| bound | coverage (the suite's agent-instants) | looseness: median of run medians "
        "| over the suite's agent-instants | runs over 3 |"
    )
    print("|---|---|---|---|---|")
    for label, coverage, values, over_instants in [
        ("today's", f"{100 * held:.2f} %", today, pooled_today),
        (
            f"today's / {suite_factor:.2f} (one factor for the suite)",
            "99.00 %",
            suite_scaled,
            pooled_today / suite_factor,
        ),
        (
            "each run's own factor, knowing the truth",
            "99 % in every run",
            shape,
            quantile(own_factor, 0.5),
        ),
    ] + [
        (
            f"today's / {f:.2f}",
            f"{100 * c:.2f} %",
            [m / f for m in today],
            pooled_today / f,
        )
        for c in at
        for f in [pooled[int((1.0 - c) * instants)]]
    ]:
        print(
            f"| {label} | {coverage} | {statistics.median(values):.2f} | {over_instants:.2f} "
            f"| {sum(v > 3 for v in values)} of {len(values)} |"
        )
    print("\nBy team size: the median over runs of e_λ rel mean, of today's looseness and of")
    print("the looseness with each run's own factor (lowest and highest too)")
    print("\n| robots | runs | e_λ rel mean | today's | each run's own factor: median | lowest | highest |")
    print("|---|---|---|---|---|---|---|")
    size = lambda name: int(name.split("-")[1])
    for n in sorted({size(name) for name, _, _ in runs}):
        at = [k for k, (name, _, _) in enumerate(runs) if size(name) == n]
        own = [shape[k] for k in at]
        print(
            f"| {n} | {len(at)} | {100 * statistics.median(errors[k] for k in at):.2f} % "
            f"| {statistics.median(today[k] for k in at):.2f} "
            f"| {statistics.median(own):.2f} | {min(own):.2f} | {max(own):.2f} |"
        )

if __name__ == "__main__":
    main(*sys.argv[1:])
