#!/usr/bin/env python3
"""A linear model of the power iteration on a radio, apart from the rest of the pipeline
(docs/results/2026-12-24-radio-null-space.md).

Twelve agents on a jittered 3 × 2 × 2 lattice (spacing 3.2 m, links within 6 m, unit
weights scaled by 0.7: λ7 6.11, λmax 119.1, against configs/lattice-12.toml's 8.67 and
119.4). Each agent steps at dt = 1 ms; it broadcasts its block every 10 steps, and each
message arrives 20 ms + U{0..9} ms later (h = 40 ms; no loss); a receiver keeps the newest.
The null-space projection is exact (centralised); the normalisation's v̄2 is either exact
or each agent's PI consensus over the same radio (lattice-12's derived γ, k_p, k_i).

Two iterations, both with the normalisation `−k3 (v̄2_i − 1) v̂_i`:

- plain: `v̂̇_i = −k2 (𝓡 v̂)_i`, the neighbours' blocks as held;
- two-path: `v̂̇_i = q_i − d (𝓡 v̂)_i`, `q̇_i = −c q_i + (c d − K c)(𝓡 v̂)^c_i`, where `(𝓡 v̂)^c`
  pairs each held neighbour block with the agent's own block of the same tick (kept in a
  history). Its gain at rest is K (so λ̂7 = (k3/K)(1 − v̄2)); the stiff modes see d, the
  slow ones K through the low-pass `q`. K c = 1/(λmax h²), d = 1/(λmax h), and c puts λ8's
  mode at critical damping: c + d λ8 − K λ7 = 2 √(K c (λ8 − λ7)).

A third set reads the projection as the agents do: each agent's PI consensus of the six
null-space moments `T_iᵀ v̂_i` over the same radio, `(P v̂)_i = T_i G⁻¹ ẑ_i` (exact
positions and Gram matrix), with the derived k_p and k_i or both lowered.

Printed: the direction error 1 − (v7·ŵ)² (ŵ: v̂'s unit part off the null space) at 2, 5
and 10 s, its decay rate, the reading at 10 s, and v̂'s null fraction ‖Pv̂‖/‖v̂‖.

    target/python-venv/bin/python scripts/radio-iteration-model.py

(numpy; about 8 min.)"""
import numpy as np

DT = 1e-3
PERIOD_STEPS = 10
DELAY_STEPS = 20
JITTER_STEPS = 10
H = (PERIOD_STEPS + DELAY_STEPS + JITTER_STEPS) * DT
K3 = 161.5
K1 = 80.77
GAMMA, K_P, K_I = 107.7, 107.7, 43.1
DURATION_S = 10.0


def framework():
    """The lattice's positions and its 𝓡."""
    rng = np.random.default_rng(12)
    p = np.array([[i * 3.2, j * 3.2, k * 3.2] for i in range(3) for j in range(2) for k in range(2)])
    p += rng.normal(0.0, 0.15, p.shape)
    n = len(p)
    m = np.zeros((3 * n, 3 * n))
    for i in range(n):
        for j in range(i + 1, n):
            e = p[i] - p[j]
            if np.linalg.norm(e) < 6.0:
                b = 0.7 * np.outer(e, e)
                m[3 * i:3 * i + 3, 3 * i:3 * i + 3] += b
                m[3 * j:3 * j + 3, 3 * j:3 * j + 3] += b
                m[3 * i:3 * i + 3, 3 * j:3 * j + 3] -= b
                m[3 * j:3 * j + 3, 3 * i:3 * i + 3] -= b
    return p, m


def skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def simulate(framework_pm, scheme, gains, consensus, projection=None, seed=1):
    """Direction error, reading and null fraction every 0.1 s of one run. `projection`:
    None for the exact projector; else the factor on k_p and k_i of the six null-space
    channels' PI consensus, through which each agent then reads `(P v̂)_i = T_i G⁻¹ ẑ_i`."""
    positions, m = framework_pm
    n = m.shape[0] // 3
    lam, vec = np.linalg.eigh(m)
    null, v7 = vec[:, :6], vec[:, 6]
    nbrs = [[j for j in range(n) if j != i and np.abs(m[3 * i:3 * i + 3, 3 * j:3 * j + 3]).sum() > 0]
            for i in range(n)]
    diag = [m[3 * i:3 * i + 3, 3 * i:3 * i + 3] for i in range(n)]
    off = {(i, j): m[3 * i:3 * i + 3, 3 * j:3 * j + 3] for i in range(n) for j in nbrs[i]}
    rng = np.random.default_rng(seed)
    x = rng.normal(size=3 * n)
    x -= null @ (null.T @ x)
    x *= np.sqrt(3 * n) / np.linalg.norm(x)
    q = np.zeros(3 * n)
    blocks = x.reshape(n, 3)
    z = (blocks ** 2).sum(axis=1) / 3.0
    w = np.zeros(n)
    sent = {}  # broadcast tick -> (x, z, w)
    own = {}   # tick -> x (each agent's own history, for the consistent product)
    held_tick = np.full((n, n), -1)
    held_x = np.tile(x, (n, 1))
    held_z = np.tile(z, (n, 1))
    held_w = np.zeros((n, n))
    in_flight = []
    k = gains.get("K", gains.get("k2"))
    centre = positions.mean(axis=0)
    t_blocks = [np.hstack([np.eye(3), -skew(positions[i] - centre)]) for i in range(n)]
    gram_inv = np.linalg.inv(sum(t.T @ t for t in t_blocks) / n)
    moments = lambda x: np.array([t_blocks[i].T @ x[3 * i:3 * i + 3] for i in range(n)])
    zn, wn = moments(x), np.zeros((n, 6))
    held_zn, held_wn = np.tile(zn[None], (n, 1, 1)), np.zeros((n, n, 6))
    out = []
    for t in range(int(DURATION_S / DT)):
        own[t] = x.copy()
        if t % PERIOD_STEPS == 0:
            sent[t] = (x.copy(), z.copy(), w.copy(), zn.copy(), wn.copy())
            for i in range(n):
                for j in nbrs[i]:
                    in_flight.append((t + DELAY_STEPS + rng.integers(0, JITTER_STEPS), i, j, t))
        waiting = []
        for arrival, i, j, tick in in_flight:
            if arrival > t:
                waiting.append((arrival, i, j, tick))
            elif tick > held_tick[i, j]:
                held_tick[i, j] = tick
                sx, sz, sw, szn, swn = sent[tick]
                held_x[i, 3 * j:3 * j + 3] = sx[3 * j:3 * j + 3]
                held_z[i, j], held_w[i, j] = sz[j], sw[j]
                held_zn[i, j], held_wn[i, j] = szn[j], swn[j]
        in_flight = waiting
        y = np.zeros(3 * n)
        y_consistent = np.zeros(3 * n)
        for i in range(n):
            xi = x[3 * i:3 * i + 3]
            yi = diag[i] @ xi
            yc = np.zeros(3)
            for j in nbrs[i]:
                xj = held_x[i, 3 * j:3 * j + 3]
                yi += off[(i, j)] @ xj
                then = own[max(held_tick[i, j], 0)][3 * i:3 * i + 3]
                yc += off[(i, j)] @ (xj - then)
            y[3 * i:3 * i + 3] = yi
            y_consistent[3 * i:3 * i + 3] = yc
        blocks = x.reshape(n, 3)
        v2 = np.repeat(z, 3) if consensus else np.full(3 * n, (x @ x) / (3 * n))
        normalisation = K3 * (v2 - 1.0) * x
        if consensus:
            u = (blocks ** 2).sum(axis=1) / 3.0
            dz, dw = np.zeros(n), np.zeros(n)
            for i in range(n):
                z_diff = sum(z[i] - held_z[i, j] for j in nbrs[i])
                w_diff = sum(w[i] - held_w[i, j] for j in nbrs[i])
                dz[i] = GAMMA * (u[i] - z[i]) - K_P * z_diff + K_I * w_diff
                dw[i] = -K_I * z_diff
            z, w = z + DT * dz, w + DT * dw
        if projection is None:
            projected = 0.0
        else:
            factor = projection
            u_n = moments(x)
            dzn, dwn = np.zeros((n, 6)), np.zeros((n, 6))
            for i in range(n):
                z_diff = sum(zn[i] - held_zn[i, j] for j in nbrs[i])
                w_diff = sum(wn[i] - held_wn[i, j] for j in nbrs[i])
                dzn[i] = GAMMA * (u_n[i] - zn[i]) - factor * (K_P * z_diff - K_I * w_diff)
                dwn[i] = -factor * K_I * z_diff
            projected = K1 * np.concatenate([t_blocks[i] @ (gram_inv @ zn[i]) for i in range(n)])
            zn, wn = zn + DT * dzn, wn + DT * dwn
        if scheme == "plain":
            x = x - DT * (gains["k2"] * y + normalisation + projected)
        else:
            c, d = gains["c"], gains["d"]
            x_next = x + DT * (q - d * y - normalisation - projected)
            q = q + DT * (-c * q + (c * d - k * c) * y_consistent)
            x = x_next
        if projection is None:
            x -= null @ (null.T @ x)
        q -= null @ (null.T @ q)
        own.pop(t - 400, None)
        sent.pop(t - 400, None)
        if t % 100 == 0:
            off_null = x - null @ (null.T @ x)
            unit = off_null / np.linalg.norm(off_null)
            reading = float(np.median(K3 / k * (1.0 - (z if consensus else np.array([(x @ x) / (3 * n)])))))
            null_fraction = np.linalg.norm(null.T @ x) / np.linalg.norm(x)
            out.append((t * DT, 1.0 - (v7 @ unit) ** 2, reading, null_fraction))
    return np.array(out), lam


def rate(series):
    keep = series[:, 1] > 1e-13
    t, e = series[keep, 0], np.log(series[keep, 1])
    start = len(t) // 4
    return -np.polyfit(t[start:], e[start:], 1)[0] / 2.0 if len(t) > 8 else float("nan")


def main():
    pm = framework()
    lam = np.linalg.eigvalsh(pm[1])
    l7, l8, lmax = lam[6], lam[7], lam[-1]
    print(f"framework: lambda7 {l7:.3f}, lambda8 {l8:.3f}, lambda_max {lmax:.1f}; h = {H:.3f} s\n")
    stiff = 1.0 / (lmax * H * H)  # K c
    d = 1.0 / (lmax * H)
    b = d * l7 - 2.0 * np.sqrt(stiff * (l8 - l7))
    c = (-b + np.sqrt(b * b + 4.0 * stiff * l7)) / 2.0
    plain = lambda f: {"k2": f / (lmax * H)}
    two_path = {"K": stiff / c, "c": c, "d": d}
    cases = [
        ("plain, k2 lambda_max h = 1.2 (the derived k2)", "plain", plain(1.2), False, None),
        ("plain, k2 lambda_max h = 2.0", "plain", plain(2.0), False, None),
        ("plain, k2 lambda_max h = 3.0", "plain", plain(3.0), False, None),
        (f"two-path, K {stiff / c:.2f}, c {c:.2f}, d {d:.3f}", "two-path", two_path, False, None),
        ("plain, k2 lambda_max h = 1.2, v̄2 through the PI consensus", "plain", plain(1.2), True, None),
        ("two-path, as above, v̄2 through the PI consensus", "two-path", two_path, True, None),
    ]
    # The projection read through the consensus of the six null-space channels, the
    # derived k_p and k_i, or both at 0.28 (lattice-12's k_p 30).
    for factor in (1.0, 0.28):
        for f in (0.4, 1.2, 2.0):
            cases.append((f"plain, k2 lambda_max h = {f}, projection through the consensus"
                          f" (k_p, k_i x {factor})", "plain", plain(f), False, factor))
        cases.append((f"two-path, projection through the consensus (k_p, k_i x {factor})",
                      "two-path", two_path, False, factor))
    print("| iteration | direction error at 2 s, 5 s, 10 s | decay rate, 1/s | reading at 10 s"
          " | null fraction, 4-10 s: mean, max |")
    print("|---|---|---|---|---|")
    for label, scheme, gains, consensus, projection in cases:
        series, _ = simulate(pm, scheme, gains, consensus, projection)
        at = {round(s[0], 1): s for s in series}
        errs = ", ".join(f"{at[t][1]:.1e}" for t in (2.0, 5.0, 9.9))
        late = series[series[:, 0] >= 4.0, 3]
        print(f"| {label} | {errs} | {rate(series):.3f} | {series[-1, 2]:.3f} "
              f"| {late.mean():.3f}, {late.max():.3f} |")


if __name__ == "__main__":
    main()
