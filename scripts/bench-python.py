#!/usr/bin/env python3
"""`rigidswarm.simulate` against `swarm sim`, side by side in one run: the same scenario,
the same work (the run directory, its figures and report.html), interleaved, so that the
machine's load falls on both alike. Prints each pair and the median ratio.

    target/python-venv/bin/python scripts/bench-python.py [CONFIG] [--rounds N]

Needs the package installed (scripts/test.sh does it) and target/release/swarm built.
"""

import argparse
import pathlib
import statistics
import subprocess
import tempfile
import time

import rigidswarm

ROOT = pathlib.Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("config", nargs="?", default=str(ROOT / "configs" / "paper-six-quadrotors.toml"))
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    swarm = ROOT / "target" / "release" / "swarm"
    scenario = rigidswarm.Scenario.load(args.config)
    cli, py, bare = [], [], []
    with tempfile.TemporaryDirectory() as scratch:
        for k in range(args.rounds):
            start = time.perf_counter()
            subprocess.run(
                [swarm, "sim", args.config, "--out", f"{scratch}/cli", "--force"],
                check=True, capture_output=True,
            )
            cli.append(time.perf_counter() - start)
            start = time.perf_counter()
            rigidswarm.simulate(scenario, f"{scratch}/py", force=True)
            py.append(time.perf_counter() - start)
            start = time.perf_counter()
            rigidswarm.simulate(scenario)
            bare.append(time.perf_counter() - start)
            print(f"round {k + 1}: swarm sim {cli[-1]:.3f} s, simulate(out) {py[-1]:.3f} s, "
                  f"simulate() {bare[-1]:.3f} s")
    m_cli, m_py, m_bare = map(statistics.median, (cli, py, bare))
    print(f"{scenario.name}, {args.rounds} rounds, medians: swarm sim {m_cli:.3f} s, "
          f"simulate(scenario, out) {m_py:.3f} s ({m_py / m_cli:.3f}x), "
          f"simulate(scenario) {m_bare:.3f} s ({m_bare / m_cli:.3f}x)")


if __name__ == "__main__":
    main()
