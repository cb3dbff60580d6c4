#!/usr/bin/env python3
"""One line for a `swarm batch` over seeds: how many seeds ended sound, the mean over the
seeds of e_λ rel mean, and the seeds that did not end sound.

    scripts/seeds-line.py BATCH_DIR LABEL CONFIG

prints `CONFIG, LABEL: SOUND / RUNS, MEAN %, [SEEDS]` from BATCH_DIR/batch.csv."""
import csv
import statistics
import sys

directory, label, config = sys.argv[1:4]
rows = list(csv.DictReader(open(f"{directory}/batch.csv")))
means = [float(r["e_lambda_rel_mean"]) for r in rows if r["e_lambda_rel_mean"] not in ("", "NaN", "nan")]
bad = sorted(int(r["seed"]) for r in rows if r["status"] != "sound")
mean = f"{100 * statistics.mean(means):.2f} %" if means else "none"
print(f"{config}, {label}: {len(rows) - len(bad)} / {len(rows)}, {mean}, {bad}")
