"""The notebook-style example runs as a script and draws the paper's figure 8."""

import json
import subprocess
import sys

import pytest

from conftest import DEFAULT_CONFIG, ROOT, run_swarm


def test_the_figure_8_example_runs_and_writes_its_figure(tmp_path, swarm):
    pytest.importorskip("matplotlib", reason="pip install matplotlib (scripts/test.sh does)")
    # The figure the example prints is the one `swarm sim` writes for the same scenario.
    run_swarm(swarm, "sim", DEFAULT_CONFIG, "--out", tmp_path / "run", "--force")
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["lambda7_min"] > summary["lambda_min"]
    out = tmp_path / "figure8.png"
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "python" / "figure8.py"), str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    expected = f"λ7 min {summary['lambda7_min']:.3f} against λmin {summary['lambda_min']}"
    assert expected in done.stdout, done.stdout
    assert out.stat().st_size > 20_000
