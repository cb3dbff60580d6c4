#!/usr/bin/env python3
"""What the certificate is made of, at the median agent-instant of one run: its parts as
`scripts/patches/certificate-parts.patch` prints them (RS_DUMP=1, every 10th agent step)
against the truth's λ7 in the run's rigidity.csv, relative to λ7, from 1 s on.

    scripts/certificate-parts.py RUN_DIR DUMP_FILE"""
import csv
import statistics
import sys
import tomllib


def main(run_dir, dump_file):
    with open(f"{run_dir}/rigidity.csv") as f:
        truth = {round(float(r["t_s"]) * 1e3): float(r["lambda7"]) for r in csv.DictReader(f)}
    with open(f"{run_dir}/config.toml", "rb") as f:
        agent_hz = tomllib.load(f)["rates"]["agent_hz"]
    rows = []
    with open(dump_file) as f:
        for line in f:
            if not line.startswith("DUMP "):
                continue
            fields = line.split()[1:]
            ms = round(int(fields[0]) / agent_hz * 1e3)
            if ms < 1000 or ms not in truth:
                continue
            theta, lower, reading, estimate, _, eps, model, lag, bound = map(float, fields[2:])
            rows.append((truth[ms], theta, lower, reading, estimate, eps, model, lag, bound))
    med = lambda f: statistics.median(f(*r) for r in rows)
    print(f"{len(rows)} agent-instants from 1 s on; medians, relative to λ7:\n")
    print("| | median |\n|---|---|")
    for label, f in [
        ("error abs(λ̂7 − λ7)", lambda l, t, lo, r, e, *_: abs(e - l) / l),
        ("λ̂7 − λ7", lambda l, t, lo, r, e, *_: (e - l) / l),
        ("the normalisation's reading − λ7", lambda l, t, lo, r, e, *_: (r - l) / l),
        ("θ − λ7", lambda l, t, lo, *_: (t - l) / l),
        ("interval's width θ − lower end", lambda l, t, lo, *_: (t - lo) / l),
        ("λ̂7 − lower end", lambda l, t, lo, r, e, *_: (e - lo) / l),
        ("residual ε", lambda l, t, lo, r, e, eps, *_: eps / l),
        ("model-error term", lambda l, t, lo, r, e, eps, m, *_: m / l),
        ("lag term", lambda l, t, lo, r, e, eps, m, lag, b: lag / l),
        ("bound", lambda l, t, lo, r, e, eps, m, lag, b: b / l),
    ]:
        print(f"| {label} | {med(f):.2e} |")
    ratio = statistics.median(r[8] / max(abs(r[4] - r[0]), 1e-300) for r in rows)
    covered = sum(abs(r[4] - r[0]) <= r[8] for r in rows) / len(rows)
    print(f"| bound / error | {ratio:.2f} |\n| covered | {100 * covered:.2f} % |")


if __name__ == "__main__":
    main(*sys.argv[1:])
