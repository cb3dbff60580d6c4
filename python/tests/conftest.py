"""Shared fixtures: the repository, the `swarm` binary the Python package is checked
against, and a way to run it."""

import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
DEFAULT_CONFIG = ROOT / "configs" / "paper-six-quadrotors.toml"


def _binary(name: str) -> pathlib.Path:
    path = ROOT / "target" / "release" / name
    if not path.is_file():
        pytest.fail(
            f"{path} is missing: the tests compare the package with the swarm command; "
            "build it first (cargo build --release)"
        )
    return path


@pytest.fixture(scope="session")
def swarm() -> pathlib.Path:
    return _binary("swarm")


def run_swarm(swarm, *args, stdin=None, check=True, timeout=600):
    """Runs `swarm ARGS`, returns (status, stdout, stderr)."""
    done = subprocess.run(
        [str(swarm), *map(str, args)],
        input=stdin,
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )
    if check and done.returncode != 0:
        raise AssertionError(f"swarm {' '.join(map(str, args))}: {done.returncode}\n{done.stderr}")
    return done.returncode, done.stdout, done.stderr


def swarm_error(stderr: str) -> str:
    """The message of `swarm: error: MESSAGE`."""
    lines = [l for l in stderr.splitlines() if l.startswith("swarm: error: ")]
    assert lines, stderr
    return lines[-1][len("swarm: error: ") :]


@pytest.fixture
def default_config() -> pathlib.Path:
    return DEFAULT_CONFIG

