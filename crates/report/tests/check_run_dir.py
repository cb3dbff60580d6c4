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
rigidity = expect("rigidity.csv", ["t_s", "lambda7", "lambda8", "lambda_gap", "edges", "e_lambda", "e_lambda_rel"] + [f"lambda7_hat_{i}" for i in range(n)] + [f"lambda8_hat_{i}" for i in range(n)])
truth = expect("truth.csv", ["t_s"] + [f"robot{i}_{q}" for i in range(n) for q in ["ref_x_m", "ref_y_m", "ref_z_m", "x_m", "y_m", "z_m", "vx_mps", "vy_mps", "vz_mps"]])
agents = expect("agents.csv", ["t_s"] + [f"agent{i}_{q}" for i in range(n) for q in ["px_hat_m", "py_hat_m", "pz_hat_m", "vx_hat", "vy_hat", "vz_hat", "lambda7_hat", "cmd_x_mps", "cmd_y_mps", "cmd_z_mps"]])
weights = expect("weights.csv", ["t_s"] + [f"{q}_{u}_{v}" for (u, v) in pairs for q in ["w", "alpha", "beta", "gamma_range", "gamma_los"]])
events = expect("events.csv", ["t_s", "event", "subject", "detail"])
if not (len(rigidity) == len(truth) == len(agents) == len(weights) > 0):
    problems.append(f"row counts differ: {len(rigidity)}, {len(truth)}, {len(agents)}, {len(weights)}")
for row in rigidity[:50]:
    float(row["lambda7"]), int(row["edges"])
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
