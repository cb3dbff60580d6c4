#!/usr/bin/env python3
"""Generate an independent set of lambda7 test vectors with numpy.

Same kinds and format as testdata/shared_rigidity_vectors.json, but from other seeds and
an implementation that shares no code with crates/rigidity: the rigidity matrix is built
row by row (m x 3n), the spectrum comes from LAPACK's eigh, the rank from an SVD of
sqrt(W) R, and the analytic gradient is checked here against central finite differences
before a case is written.

    pip install numpy && python3 scripts/gen_rigidity_vectors.py > testdata/independent_rigidity_vectors.json
"""
import itertools
import json
import sys

import numpy as np

SEED = 20261212


def rigidity_matrix(p, edges):
    n = len(p)
    r = np.zeros((len(edges), 3 * n))
    for k, (i, j) in enumerate(edges):
        d = p[i] - p[j]
        r[k, 3 * i:3 * i + 3] = d
        r[k, 3 * j:3 * j + 3] = -d
    return r


def spectrum(p, edges, w):
    r = rigidity_matrix(p, edges)
    m = r.T @ np.diag(w) @ r
    vals, vecs = np.linalg.eigh(m)
    return vals, vecs, r


def lambda7(p, edges, w):
    return spectrum(p, edges, w)[0][6]


def analytic_gradient(p, edges, w, v):
    g = np.zeros_like(p)
    for (i, j), wij in zip(edges, w):
        dv = v[i] - v[j]
        s = (p[i] - p[j]) @ dv
        g[i] += 2 * wij * s * dv
        g[j] -= 2 * wij * s * dv
    return g


def fd_gradient(p, edges, w, h=1e-6):
    g = np.zeros_like(p)
    for i in range(len(p)):
        for a in range(3):
            q = p.copy(); q[i, a] += h
            lp = lambda7(q, edges, w)
            q[i, a] -= 2 * h
            lm = lambda7(q, edges, w)
            g[i, a] = (lp - lm) / (2 * h)
    return g


def case(kind, p, edges, w):
    n = len(p)
    vals, vecs, r = spectrum(p, edges, w)
    lmax = max(1.0, vals[-1])
    tol = 1e-8 * lmax
    weighted = np.sqrt(np.asarray(w))[:, None] * r
    sv = np.linalg.svd(weighted, compute_uv=False)
    rank = int(np.sum(sv ** 2 > tol))
    rigid = bool(vals[6] > tol)
    assert rigid == (rank == 3 * n - 6), (kind, rank, vals[6])
    gradient = None
    if rigid and vals[7] - vals[6] > 1e-6 * lmax:
        v = vecs[:, 6].reshape(n, 3)
        g = analytic_gradient(p, edges, w, v)
        fd = fd_gradient(p, edges, w)
        assert np.max(np.abs(g - fd)) <= 1e-5 * max(1.0, np.max(np.abs(g))), kind
        gradient = g.tolist()
    return {
        "kind": kind,
        "positions": p.tolist(),
        "edges": [list(e) for e in edges],
        "weights": list(map(float, w)),
        "expected": {
            "lambda7": float(vals[6]),
            "lambda8": float(vals[7]) if 3 * n >= 8 else None,
            "rank": rank,
            "infinitesimally_rigid": rigid,
            "gradient": gradient,
        },
    }


def complete(n):
    return list(itertools.combinations(range(n), 2))


def connected_sparse(rng, n):
    """A random spanning tree plus random extra edges."""
    edges = set()
    for v in range(1, n):
        edges.add((int(rng.integers(0, v)), v))
    extra = [e for e in complete(n) if e not in edges]
    rng.shuffle(extra)
    for e in extra[: int(rng.integers(n, 3 * n))]:
        edges.add(tuple(e))
    return sorted(edges)


def main():
    rng = np.random.default_rng(SEED)
    cases = []
    for _ in range(10):
        n = int(rng.integers(4, 10))
        p = rng.uniform(-3, 3, (n, 3))
        cases.append(case("random_complete", p, complete(n), [1.0] * len(complete(n))))

        n = int(rng.integers(5, 11))
        p = rng.uniform(-3, 3, (n, 3))
        e = connected_sparse(rng, n)
        cases.append(case("random_sparse", p, e, [1.0] * len(e)))

        n = int(rng.integers(4, 9))
        p = rng.uniform(-3, 3, (n, 3))
        normal = rng.normal(size=3); normal /= np.linalg.norm(normal)
        p -= np.outer(p @ normal, normal)  # project onto a plane through the origin
        p += rng.uniform(-2, 2, 3)
        cases.append(case("planar", p, complete(n), [1.0] * len(complete(n))))

        n = int(rng.integers(3, 8))
        direction = rng.normal(size=3); direction /= np.linalg.norm(direction)
        p = np.outer(rng.uniform(-3, 3, n), direction) + rng.uniform(-2, 2, 3)
        cases.append(case("collinear", p, complete(n), [1.0] * len(complete(n))))

        n = int(rng.integers(3, 9))
        p = rng.uniform(-3, 3, (n, 3))
        e = complete(n)
        cases.append(case("weighted", p, e, rng.uniform(0.05, 1.0, len(e)).tolist()))

        # K_{n-1} plus a last vertex on exactly three edges, one of them weighted 0.
        n = int(rng.integers(5, 9))
        p = rng.uniform(-3, 3, (n, 3))
        e = complete(n - 1) + [(a, n - 1) for a in sorted(rng.choice(n - 1, 3, replace=False).tolist())]
        w = [1.0] * len(e)
        w[len(e) - 1 - int(rng.integers(0, 3))] = 0.0
        cases.append(case("zero_weight_cut", p, e, w))
    json.dump({"about": __doc__.strip().splitlines()[0] + f" Seed {SEED}.", "cases": cases},
              sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
