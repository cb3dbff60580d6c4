"""The notebook-style example runs as a script and draws the paper's figure 8."""

import subprocess
import sys

import pytest

from conftest import ROOT


def test_the_figure_8_example_runs_and_writes_its_figure(tmp_path):
    pytest.importorskip("matplotlib", reason="pip install matplotlib (scripts/test.sh does)")
    out = tmp_path / "figure8.png"
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "python" / "figure8.py"), str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "λ7 min 8.792 against λmin 7.5" in done.stdout
    assert out.stat().st_size > 20_000
