"""`rigidswarm.rigidity` against `swarm rigidity` (the same figures to 1e-12) and against
PyRigi's infinitesimal-rigidity test on random frameworks, rigid and flexible."""

import json

import numpy as np
import pytest

import rigidswarm
from conftest import ROOT, run_swarm, swarm_error

VECTORS = sorted((ROOT / "configs" / "rigidity").glob("*.json"))


def assert_close(a, b, what):
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    assert a.shape == b.shape, what
    assert np.all(np.abs(a - b) <= 1e-12 * np.maximum(1.0, np.abs(b))), what


def compare(ours, theirs):
    for key in ("n", "rank", "infinitesimally_rigid"):
        assert ours[key] == theirs[key], key
    for key in ("lambda7", "lambda8", "eigenvalues", "weights", "edges"):
        assert_close(ours[key], theirs[key], key)
    # The eigenvector is defined (up to sign) only where lambda7 is simple; elsewhere any
    # vector of its eigenspace is an answer.
    if theirs["gradient"] is not None:
        assert_close(ours["eigenvector"], theirs["eigenvector"], "eigenvector")
    assert (ours["gradient"] is None) == (theirs["gradient"] is None)
    if theirs["gradient"] is not None:
        assert_close(ours["gradient"], theirs["gradient"], "gradient")


@pytest.mark.parametrize("vector", VECTORS, ids=[v.stem for v in VECTORS])
def test_the_projects_test_vectors_agree_with_swarm_rigidity(swarm, vector):
    data = json.loads(vector.read_text())
    _, out, _ = run_swarm(swarm, "rigidity", vector)
    theirs = json.loads(out)
    ours = rigidswarm.rigidity(data["positions"], data.get("edges"), data.get("weights"))
    compare(ours, theirs)
    assert ours["eigenvector"].shape == (len(data["positions"]), 3)


def test_weights_from_a_scenarios_weights_table_agree_with_swarm_rigidity(swarm):
    rng = np.random.default_rng(7)
    # A jittered 3 x 3 x 2 lattice, 2.5 m apart: every pair farther than the collision
    # distances, the far corners beyond the sensing range.
    grid = np.array([[x, y, z] for x in range(3) for y in range(3) for z in range(2)], float)
    positions = 2.5 * grid + rng.uniform(-0.3, 0.3, size=grid.shape)
    params = {"sensing_range": 7.0, "sensing_fade_start": 5.0, "formation_distance": 3.5}
    text = json.dumps({"positions": positions.tolist(), "params": params})
    _, out, _ = run_swarm(swarm, "rigidity", "-", stdin=text)
    ours = rigidswarm.rigidity(positions, params=params)
    compare(ours, json.loads(out))
    assert ours["infinitesimally_rigid"] and ours["gradient"] is not None
    # Far pairs are out of sensing range: weight 0; the others are in (0, 1].
    distance = np.linalg.norm(positions[ours["edges"][:, 0]] - positions[ours["edges"][:, 1]], axis=1)
    assert np.all(ours["weights"][distance >= 7.0] == 0.0)
    assert np.all(ours["weights"] <= 1.0)


def test_the_eigenvector_is_the_unit_eigenvector_of_lambda7():
    rng = np.random.default_rng(3)
    p = rng.normal(size=(7, 3))
    r = rigidswarm.rigidity(p)
    v = r["eigenvector"]
    assert abs(np.sum(v * v) - 1.0) < 1e-12
    # λ7 = Σ w_ij ((p_i − p_j)·(v_i − v_j))² for the unit eigenvector (weights 1 here).
    i, j = r["edges"][:, 0], r["edges"][:, 1]
    quotient = np.sum(r["weights"] * np.einsum("ek,ek->e", p[i] - p[j], v[i] - v[j]) ** 2)
    assert abs(quotient - r["lambda7"]) < 1e-10 * r["lambda7"]


def random_framework(rng):
    n = int(rng.integers(4, 9))
    positions = rng.integers(-4, 5, size=(n, 3)).astype(float)
    if rng.random() < 0.15:
        positions[:, 2] = 0.0  # coplanar: flexible whatever the edges
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    keep = rng.random(len(pairs)) < rng.uniform(0.45, 1.0)
    edges = [pair for pair, k in zip(pairs, keep) if k]
    return positions, edges


def test_infinitesimal_rigidity_agrees_with_pyrigi_on_100_random_frameworks():
    pyrigi = pytest.importorskip("pyrigi", reason="pip install pyrigi (scripts/test.sh does)")
    rng = np.random.default_rng(2026)
    outcomes = {True: 0, False: 0}
    checked = 0
    while checked < 100:
        positions, edges = random_framework(rng)
        n = len(positions)
        if len({tuple(p) for p in positions}) < n or not edges:
            continue
        graph = pyrigi.Graph.from_vertices_and_edges(list(range(n)), edges)
        framework = pyrigi.Framework(graph, {i: list(map(int, positions[i])) for i in range(n)})
        expected = framework.is_inf_rigid()
        ours = rigidswarm.rigidity(positions, edges)
        assert ours["infinitesimally_rigid"] == expected, (positions.tolist(), edges)
        assert (ours["rank"] == 3 * n - 6) == expected
        outcomes[expected] += 1
        checked += 1
    # Both answers occur, and often: the test can fail either way.
    assert outcomes[True] >= 20 and outcomes[False] >= 20, outcomes


@pytest.mark.parametrize(
    "framework",
    [
        {"positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], "edges": [[0, 9]]},
        {"positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], "edges": [[1, 1]]},
        {"positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], "edges": [[0, 1], [1, 0]]},
        {"positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], "edges": [[0, 1]], "weights": [-1]},
        {"positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], "weights": [1, 2]},
        {"positions": [[0, 0, 0], [1, 0, 0]]},
        {"positions": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 2e6]]},
    ],
)
def test_a_framework_swarm_refuses_raises_value_error_with_its_message(swarm, framework):
    status, _, err = run_swarm(swarm, "rigidity", "-", stdin=json.dumps(framework), check=False)
    assert status == 2
    expected = swarm_error(err)
    with pytest.raises(ValueError) as raised:
        rigidswarm.rigidity(framework["positions"], framework.get("edges"), framework.get("weights"))
    assert "<stdin>: " + str(raised.value) == expected


def test_nan_positions_raise_value_error_naming_the_position():
    with pytest.raises(ValueError, match=r"positions\[1\] = \[1.0, 0.0, NaN\]: coordinates must be finite"):
        rigidswarm.rigidity([[0, 0, 0], [1, 0, float("nan")], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(ValueError, match="params"):
        rigidswarm.rigidity(np.eye(3) * 3, params={"sensing_rang": 3.0})
