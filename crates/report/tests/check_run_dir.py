#!/usr/bin/env python3
"""Loads every CSV of a run directory with Python's csv module and checks the headers
the README states. Exit status 0 when all hold; one line per problem otherwise."""
import csv
import json
import sys
from pathlib import Path

run = Path(sys.argv[1])
n = int(sys.argv[2])
problems = []

def load(name):
    with open(run / name, newline="") as f:
        reader = csv.DictReader(f)
        return reader.fieldnames, list(reader)

def expect(name, header):
    fields, rows = load(name)
    if fields != header:
        problems.append(f"{name}: header {fields[:8]}... differs from the documented one")
    return rows

pairs = [(u, v) for u in range(n) for v in range(u + 1, n)]
rigidity = expect("rigidity.csv", ["t_s", "lambda7", "lambda8", "lambda_gap", "edges", "e_lambda", "e_lambda_rel"] + [f"lambda7_hat_{i}" for i in range(n)] + [f"lambda8_hat_{i}" for i in range(n)] + [f"lambda7_bound_{i}" for i in range(n)])
truth = expect("truth.csv", ["t_s"] + [f"robot{i}_{q}" for i in range(n) for q in ["ref_x_m", "ref_y_m", "ref_z_m", "x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps"]])
agents = expect("agents.csv", ["t_s"] + [f"agent{i}_{q}" for i in range(n) for q in ["px_hat_m", "py_hat_m", "pz_hat_m", "vx_hat", "vy_hat", "vz_hat", "lambda7_hat", "cmd_x_mps", "cmd_y_mps", "cmd_z_mps"]])
weights = expect("weights.csv", ["t_s", "u", "v", "w", "alpha", "beta", "gamma_range", "gamma_los"])
events = expect("events.csv", ["t_s", "event", "subject", "detail"])
if not (len(rigidity) == len(truth) == len(agents) > 0):
    problems.append(f"row counts differ: {len(rigidity)}, {len(truth)}, {len(agents)}")
# Long form: the sensed pairs of each logged instant; the pairs with W > 0 are its edges.
instants = {row["t_s"]: row for row in rigidity}
positive = {}
for row in weights:
    if row["t_s"] not in instants:
        problems.append(f"weights.csv: t_s {row['t_s']} is not an instant of rigidity.csv")
        break
    if (int(row["u"]), int(row["v"])) not in pairs:
        problems.append(f"weights.csv: pair {row['u']}-{row['v']} is not u < v < {n}")
        break
    product = float(row["alpha"]) * float(row["beta"]) * float(row["gamma_range"]) * float(row["gamma_los"])
    if abs(product - float(row["w"])) > 1e-9:
        problems.append(f"weights.csv: w {row['w']} is not the product of its factors ({product})")
        break
    positive[row["t_s"]] = positive.get(row["t_s"], 0) + (float(row["w"]) > 0)
for t, row in list(instants.items())[:200]:
    if positive.get(t, 0) != int(row["edges"]):
        problems.append(f"t_s {t}: {positive.get(t, 0)} pairs with W > 0 in weights.csv, edges {row['edges']} in rigidity.csv")
        break
kinds = {e["event"] for e in events}
allowed = {"edge lost", "edge gained", "collision", "agent died", "operator input on", "operator input off"}
if not kinds <= allowed:
    problems.append(f"unknown events {kinds - allowed}")
for e in events:
    if e["event"] == "edge lost" and e["detail"] not in ("range", "occlusion"):
        problems.append(f"edge lost without a cause: {e}")
    if e["event"].startswith("edge") and len(e["subject"].split("-")) != 2:
        problems.append(f"edge event without its pair: {e}")
meta = json.load(open(run / "meta.json"))
for key in ["version", "git_commit", "seed", "mode", "config_hash", "host", "start_utc", "end_utc", "exit_reason"]:
    if key not in meta:
        problems.append(f"meta.json lacks {key}")
for p in problems:
    print(p)
sys.exit(1 if problems else 0)
