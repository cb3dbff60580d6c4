"""`rigidswarm.batch`: many runs in this process with `swarm batch`'s machinery; each
result is the run `simulate` gives alone."""

import json

import pytest

import rigidswarm
from conftest import ROOT, run_swarm

FIGURES = ("lambda7_min", "e_lambda_rel_mean", "oscillation_median", "min_pair_distance")


def test_one_scenario_over_seeds_gives_each_seeds_run(default_config, tmp_path):
    scenario = rigidswarm.Scenario.load(default_config, duration=4)
    results = rigidswarm.batch(scenario, seeds=[5, 1, 3], jobs=2, out=tmp_path)
    assert [r.seed for r in results] == [5, 1, 3]
    for result in results:
        assert result.status == "sound" and result.error is None
        alone = rigidswarm.simulate(scenario.with_overrides(seed=result.seed))
        for key in FIGURES:
            assert result.summary[key] == alone.summary[key], key
        assert result.load().positions.tobytes() == alone.positions.tobytes()


def test_a_suite_keeps_its_order_and_says_which_run_is_not_sound(swarm, default_config, tmp_path):
    sound = rigidswarm.Scenario.load(ROOT / "configs" / "open-field.toml", duration=3)
    # Six robots less one: five cannot be rigid in 3-D with the others' links, so the run
    # ends unsound (rigidity lost after the kill).
    kill = '[{kind="kill", agent=3, at=2.0}]'
    broken = rigidswarm.Scenario.load(default_config, duration=4, set=[f"faults={kill}"], seed=2)
    results = rigidswarm.batch([sound, broken], jobs=2)
    assert [r.name for r in results] == [sound.name, broken.name]
    assert [r.status for r in results] == ["sound", "unsound"]
    assert [r.seed for r in results] == [sound.seed, 2]
    assert results[1].summary["failures"]
    # swarm batch's row for the same run says the same.
    run_swarm(swarm, "batch", default_config, "--seeds", "2", "--duration", "4",
              "--set", f"faults={kill}", "--out", tmp_path / "b", check=False)
    batch_summary = json.loads((tmp_path / "b" / "batch_summary.json").read_text())
    assert (batch_summary["sound"], batch_summary["unsound"]) == (0, 1)
    row = (tmp_path / "b" / "batch.csv").read_text().splitlines()[1].split(",")
    assert row[:3] == ["2", "unsound", ";".join(results[1].summary["failures"])]
    assert results[1].summary["failures"] == ["rigidity_lost"]


def test_bad_arguments_are_refused():
    scenario = rigidswarm.Scenario.from_toml((ROOT / "configs" / "open-field.toml").read_text())
    with pytest.raises(ValueError, match="seeds"):
        rigidswarm.batch(scenario)
    with pytest.raises(ValueError, match="seeds"):
        rigidswarm.batch([scenario], seeds=[1])
    with pytest.raises(ValueError, match="jobs"):
        rigidswarm.batch([scenario], jobs=0)
    with pytest.raises(ValueError, match="Scenario"):
        rigidswarm.batch(["configs/open-field.toml"])
    assert rigidswarm.batch([]) == []
