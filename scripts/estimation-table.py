#!/usr/bin/env python3
"""The estimation tables of a suite (docs/results/*-estimation.md): e_λ rel mean and p95 by
team size and family, how many scenarios meet the estimation aims (mean ≤ 2 %, p95 ≤ 5 %),
and the certificate's coverage and looseness, from the suite.csv files `swarm batch DIR`
writes.

    scripts/estimation-table.py LABEL=SUITE_DIR [LABEL=SUITE_DIR ...]

Each SUITE_DIR holds a suite.csv; a label may join several with '+' (LABEL=DIR1+DIR2).
Only scenarios present under every label are compared (the same files, side by side).
"""

import csv
import statistics
import sys
from collections import defaultdict


def load(spec):
    rows = {}
    for directory in spec.split("+"):
        with open(f"{directory}/suite.csv", newline="") as f:
            for r in csv.DictReader(f):
                rows[r["name"]] = r
    return rows


def num(r, key):
    try:
        return float(r[key])
    except (KeyError, ValueError):
        return float("nan")


def meets(r):
    return num(r, "e_lambda_rel_mean") <= 0.02 and num(r, "e_lambda_rel_p95") <= 0.05


def pct(x):
    return "–" if x != x else f"{100 * x:.2f} %"


def main(args):
    if not args or any("=" not in a for a in args):
        sys.exit(__doc__)
    suites = [(a.split("=", 1)[0], load(a.split("=", 1)[1])) for a in args]
    names = sorted(set.intersection(*(set(rows) for _, rows in suites)))
    print(f"{len(names)} scenarios under every label.\n")
    print("| label | sound | meet e_λ aims (mean ≤ 2 %, p95 ≤ 5 %) | median e_λ rel mean | worst e_λ rel mean | worst p95 |")
    print("|---|---|---|---|---|---|")
    for label, rows in suites:
        rs = [rows[n] for n in names]
        means = [num(r, "e_lambda_rel_mean") for r in rs]
        print(
            f"| {label} | {sum(r['status'] == 'sound' for r in rs)} / {len(rs)} "
            f"| {sum(meets(r) for r in rs)} / {len(rs)} | {pct(statistics.median(means))} "
            f"| {pct(max(means))} | {pct(max(num(r, 'e_lambda_rel_p95') for r in rs))} |"
        )
    for key, title in [("n", "robots"), ("family", "team family")]:
        groups = sorted({rows[n][key] for n in names for _, rows in suites[:1]},
                        key=lambda g: (len(g), g))
        print(f"\nBy {title}: scenarios meeting the aims, median and worst e_λ rel mean.\n")
        print(f"| {title} | " + " | ".join(label for label, _ in suites) + " |")
        print("|---|" + "---|" * len(suites))
        for g in groups:
            cells = []
            for _, rows in suites:
                rs = [rows[n] for n in names if rows[n][key] == g]
                means = [num(r, "e_lambda_rel_mean") for r in rs]
                cells.append(
                    f"{sum(meets(r) for r in rs)}/{len(rs)}, {pct(statistics.median(means))}, {pct(max(means))}"
                )
            print(f"| {g} | " + " | ".join(cells) + " |")
    for label, rows in suites:
        rs = [rows[n] for n in names]
        coverage = [num(r, "certificate_coverage") for r in rs]
        coverage = [c for c in coverage if c == c]
        if not coverage:
            continue
        ratio = [num(r, "certificate_ratio_median") for r in rs]
        ratio = [x for x in ratio if x == x]
        # Every run logs the same instants, n agents at each: weighting by n pools them.
        weighted = [(int(r["n"]), num(r, "certificate_coverage")) for r in rs]
        weighted = [(n, c) for n, c in weighted if c == c]
        pooled = sum(n * c for n, c in weighted) / sum(n for n, _ in weighted)
        print(
            f"\nCertificate, {label}: held at {pct(pooled)} of all agent-instants; per scenario median {pct(statistics.median(coverage))}, "
            f"worst {pct(min(coverage))}, {sum(c >= 0.99 for c in coverage)} / {len(coverage)} scenarios at ≥ 99 %; "
            f"median bound / error per scenario: median {statistics.median(ratio):.2f}, worst {max(ratio):.2f}, "
            f"{sum(x <= 3 for x in ratio)} / {len(ratio)} at ≤ 3."
        )


if __name__ == "__main__":
    try:
        main(sys.argv[1:])
    except BrokenPipeError:
        sys.stderr.close()
