"""`rigidswarm.Scenario`: loads, overrides and checks exactly as `swarm check` does, and
refuses what it refuses with its message."""

import pytest

import rigidswarm
from conftest import ROOT, run_swarm, swarm_error

# Every scenario of the repository (iceoryx2.toml configures the middleware).
CONFIGS = sorted(c for c in (ROOT / "configs").glob("*.toml") if c.stem != "iceoryx2")


@pytest.mark.parametrize("config", CONFIGS, ids=[c.stem for c in CONFIGS])
def test_check_returns_what_swarm_check_prints(swarm, config):
    _, out, _ = run_swarm(swarm, "check", config)
    printed = out.splitlines()
    scenario = rigidswarm.Scenario.load(config)
    report = scenario.check()
    assert printed[0] == f"{config}: ok"
    assert [f"{label:<14} {text}" for label, text in report["lines"]] == printed[1:]
    assert f"{report['lambda7']:.6f}" == dict(report["lines"])["start lambda7"]
    assert report["n"] == scenario.n and report["scenario"] == scenario.name
    assert report["warnings"] == [text for label, text in report["lines"] if label == "warning"]


def test_set_seed_and_duration_are_the_command_lines_flags(swarm, default_config):
    flags = ["--set", "controller.law=gradient", "--set", "estimator.position_gain=1.0",
             "--set", "seed=9", "--set", "duration=12.5"]
    _, out, _ = run_swarm(swarm, "check", default_config, *flags)
    scenario = rigidswarm.Scenario.load(
        default_config,
        set={"controller.law": "gradient", "estimator.position_gain": 1.0},
        seed=9,
        duration=12.5,
    )
    assert (scenario.seed, scenario.duration) == (9, 12.5)
    assert [f"{l:<14} {t}" for l, t in scenario.check()["lines"]] == out.splitlines()[1:]
    # The same, as a list of assignments, and from the text.
    listed = rigidswarm.Scenario.load(
        default_config, set=["controller.law=gradient", "estimator.position_gain=1.0"], seed=9, duration=12.5
    )
    text = rigidswarm.Scenario.from_toml(
        default_config.read_text(), set={"controller.law": "gradient", "estimator.position_gain": 1.0},
        seed=9, duration=12.5,
    )
    assert scenario.to_toml() == listed.to_toml() == text.to_toml()
    assert scenario.with_overrides(seed=4).seed == 4
    assert scenario.with_overrides(seed=4).duration == 12.5


@pytest.mark.parametrize(
    "overrides",
    [
        ["potential.lambda_min=-1"],
        ["estimator.mode=psychic"],
        ["controller.no_such_key=1"],
        ["rates.agent_hz=0"],
        ["agents.special=99"],
        ["duration=nan"],
        ["estimator.projected.k2=1e9", "estimator.gains=explicit"],
    ],
)
def test_a_config_swarm_check_refuses_raises_value_error_with_its_message(swarm, default_config, overrides):
    args = [a for o in overrides for a in ("--set", o)]
    status, _, err = run_swarm(swarm, "check", default_config, *args, check=False)
    assert status == 2, err
    with pytest.raises(ValueError) as raised:
        rigidswarm.Scenario.load(default_config, set=overrides).check()
    assert str(raised.value) == swarm_error(err)


def test_an_unreadable_file_and_bad_toml_are_refused_by_name(swarm, tmp_path):
    missing = tmp_path / "missing.toml"
    _, _, err = run_swarm(swarm, "check", missing, check=False)
    with pytest.raises(ValueError) as raised:
        rigidswarm.Scenario.load(missing)
    assert str(raised.value) == swarm_error(err)
    with pytest.raises(ValueError, match="<string>"):
        rigidswarm.Scenario.from_toml("name = [")
    with pytest.raises(ValueError, match="set"):
        rigidswarm.Scenario.from_toml("name = 'x'", set={"seed": object()})
