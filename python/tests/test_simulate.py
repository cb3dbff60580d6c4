"""`rigidswarm.simulate` and `rigidswarm.load_run`: the same files as `swarm sim`, byte for
byte; the arrays are the files' columns; a run directory `swarm report` refuses is refused
with its message; Ctrl-C ends a run with its files written."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import rigidswarm
from conftest import ROOT, run_swarm, swarm_error

FILES = ("rigidity.csv", "truth.csv", "agents.csv", "weights.csv", "events.csv", "config.toml")


def test_simulate_writes_the_files_of_swarm_sim_byte_for_byte(swarm, default_config, tmp_path):
    run_swarm(swarm, "sim", default_config, "--seed", "3", "--out", tmp_path / "cli")
    scenario = rigidswarm.Scenario.load(default_config, seed=3)
    run = rigidswarm.simulate(scenario, tmp_path / "py")
    for name in FILES:
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    assert (tmp_path / "py" / "report.html").is_file()
    assert run.summary == json.loads((tmp_path / "py" / "summary.json").read_text())
    assert run.summary["completed"] and not run.summary["failures"]


def test_the_arrays_are_the_columns_of_the_run_directory(swarm, default_config, tmp_path):
    run_swarm(swarm, "sim", default_config, "--duration", "6", "--out", tmp_path / "cli")
    run = rigidswarm.simulate(rigidswarm.Scenario.load(default_config, duration=6))
    assert run.path is None
    n, rows = 6, len(run.t)
    truth = np.genfromtxt(tmp_path / "cli" / "truth.csv", delimiter=",", names=True)
    rigidity = np.genfromtxt(tmp_path / "cli" / "rigidity.csv", delimiter=",", names=True)
    agents = np.genfromtxt(tmp_path / "cli" / "agents.csv", delimiter=",", names=True)
    assert rows == len(truth) > 100
    np.testing.assert_array_equal(run.t, truth["t_s"])
    for i in range(n):
        for k, axis in enumerate("xyz"):
            np.testing.assert_array_equal(run.positions[:, i, k], truth[f"robot{i}_{axis}_m"])
            np.testing.assert_array_equal(run.references[:, i, k], truth[f"robot{i}_ref_{axis}_m"])
            np.testing.assert_array_equal(run.estimates[:, i, k], agents[f"agent{i}_p{axis}_hat_m"])
            np.testing.assert_array_equal(run.commands[:, i, k], agents[f"agent{i}_cmd_{axis}_mps"])
        np.testing.assert_array_equal(run.lambda7_hat[:, i], rigidity[f"lambda7_hat_{i}"])
    for name in ("lambda7", "lambda8", "e_lambda_rel", "edges"):
        np.testing.assert_array_equal(getattr(run, name), rigidity[name])
    assert run.positions.shape == (rows, n, 3) and run.lambda7_hat.shape == (rows, n)
    # The same run read back from swarm sim's directory.
    cli = rigidswarm.load_run(tmp_path / "cli")
    np.testing.assert_array_equal(cli.positions, run.positions)
    np.testing.assert_array_equal(cli.weights["w"], run.weights["w"])
    frame = run.to_pandas()
    assert frame.shape == (rows, 6 * 9 + 6 * 10 + 6 + 3 * 6)
    np.testing.assert_array_equal(frame["robot2_x_m"].to_numpy(), run.positions[:, 2, 0])


def test_an_occupied_run_directory_is_refused_as_swarm_sim_refuses_it(swarm, default_config, tmp_path):
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "notes.txt").write_text("mine")
    status, _, err = run_swarm(swarm, "sim", default_config, "--out", tmp_path / "taken", check=False)
    assert status == 2
    with pytest.raises(ValueError) as raised:
        rigidswarm.simulate(rigidswarm.Scenario.load(default_config), tmp_path / "taken")
    assert str(raised.value) == swarm_error(err)
    assert (tmp_path / "taken" / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize(
    "damage",
    ["summary_brace", "summary_null", "meta_list", "no_rigidity", "rigidity_text", "truth_short"],
)
def test_a_run_directory_swarm_report_refuses_raises_value_error_with_its_message(
    swarm, default_config, tmp_path, damage
):
    run = tmp_path / "run"
    run_swarm(swarm, "sim", default_config, "--duration", "3", "--out", run)
    if damage == "summary_brace":
        (run / "summary.json").write_text("{")
    elif damage == "summary_null":
        (run / "summary.json").write_text("null")
    elif damage == "meta_list":
        (run / "meta.json").write_text("[]")
    elif damage == "no_rigidity":
        (run / "rigidity.csv").unlink()
    elif damage == "rigidity_text":
        lines = (run / "rigidity.csv").read_text().splitlines()
        lines[5] = "abc," + lines[5].split(",", 1)[1]
        (run / "rigidity.csv").write_text("\n".join(lines) + "\n")
    elif damage == "truth_short":
        lines = (run / "truth.csv").read_text().splitlines()
        (run / "truth.csv").write_text("\n".join(lines[:-10]) + "\n")
    status, _, err = run_swarm(swarm, "report", run, check=False)
    assert status == 2, err
    with pytest.raises(ValueError) as raised:
        rigidswarm.load_run(run)
    assert str(raised.value) == swarm_error(err)


def test_a_multi_process_run_reads_as_the_in_process_one(swarm, default_config, tmp_path):
    out = tmp_path / "launch"
    run_swarm(swarm, "launch", default_config, "--duration", "3", "--out", out,
              "--run-id", f"pytest-{os.getpid()}", timeout=300)
    launched = rigidswarm.load_run(out)
    alone = rigidswarm.simulate(rigidswarm.Scenario.load(default_config, duration=3))
    np.testing.assert_array_equal(launched.positions, alone.positions)
    np.testing.assert_array_equal(launched.lambda7_hat, alone.lambda7_hat)
    assert json.loads((out / "meta.json").read_text())["mode"] != "in_process"


INTERRUPTED = textwrap.dedent(
    """
    import sys, rigidswarm
    scenario = rigidswarm.Scenario.load(sys.argv[1], duration=100000)
    print("started", flush=True)
    try:
        rigidswarm.simulate(scenario, sys.argv[2])
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        sys.exit(7)
    sys.exit(1)
    """
)


def test_ctrl_c_ends_a_run_with_its_files_written_and_raises_keyboard_interrupt(default_config, tmp_path):
    out = tmp_path / "stopped"
    child = subprocess.Popen(
        [sys.executable, "-c", INTERRUPTED, str(default_config), str(out)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout.readline().strip() == "started"
        deadline = time.monotonic() + 60
        while not (out / "rigidity.csv").is_file() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)
        child.send_signal(signal.SIGINT)
        assert child.wait(timeout=60) == 7
        assert "interrupted" in child.stdout.read()
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False
    run = rigidswarm.load_run(out)
    assert 0.5 < run.t[-1] < 100000
