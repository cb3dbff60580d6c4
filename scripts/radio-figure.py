#!/usr/bin/env python3
"""The radio sweep's table and figure (scripts/radio-sweep.sh): from OUT/runs/*/summary.json
to OUT/sweep.csv, OUT/sweep.md and OUT/sweep.svg (one panel per scenario: a cell per rate and
loss x delay, coloured by e_lambda rel mean, crossed where the run is not sound). Standard
library only.

    python3 scripts/radio-figure.py OUT
"""
import json
import math
import pathlib
import re
import sys

out = pathlib.Path(sys.argv[1])
rows = []
for summary in sorted(out.glob("runs/*/summary.json")):
    m = re.fullmatch(r"(.+)-r(\d+)-l([\d.]+)-d([\d.]+)", summary.parent.name)
    if not m:
        continue
    s = json.loads(summary.read_text())
    rows.append({
        "scenario": m[1],
        "rate_hz": int(m[2]),
        "loss": float(m[3]),
        "delay_s": float(m[4]),
        "sound": s["completed"] and not s.get("failures"),
        "lambda7_min_over_lambda_min": s["lambda7_min"] / s["lambda_min"],
        "e_lambda_rel_mean": s["e_lambda_rel_mean"],
        "e_lambda_rel_p95": s["e_lambda_rel_p95"],
        "oscillation_median": s["oscillation_median"],
        "kbit_s_per_robot": 8 * s["comms_bytes_per_robot_per_s"] / 1000,
    })
if not rows:
    sys.exit(f"no runs under {out}/runs")
keys = list(rows[0])
with open(out / "sweep.csv", "w") as f:
    f.write(",".join(keys) + "\n")
    for r in rows:
        f.write(",".join(str(r[k]) for k in keys) + "\n")

scenarios = sorted({r["scenario"] for r in rows})
rates = sorted({r["rate_hz"] for r in rows}, reverse=True)
losses = sorted({r["loss"] for r in rows})
delays = sorted({r["delay_s"] for r in rows})
at = {(r["scenario"], r["rate_hz"], r["loss"], r["delay_s"]): r for r in rows}


def pct(x):
    return "nan" if x is None or not math.isfinite(x) else f"{100 * x:.2f} %"


with open(out / "sweep.md", "w") as f:
    for sc in scenarios:
        f.write(f"\n### {sc}: e_λ rel mean (✗ = not sound)\n\n")
        f.write("| rate | " + " | ".join(f"loss {100 * l:.0f} %, delay {1000 * d:.0f} ms" for l in losses for d in delays) + " |\n")
        f.write("|---" * (1 + len(losses) * len(delays)) + "|\n")
        for rate in rates:
            cells = []
            for l in losses:
                for d in delays:
                    r = at.get((sc, rate, l, d))
                    cells.append("–" if r is None else pct(r["e_lambda_rel_mean"]) + ("" if r["sound"] else " ✗"))
            f.write(f"| {rate} Hz | " + " | ".join(cells) + " |\n")


def colour(e):
    # Green at 0.1 % or less, red at 30 % or more, on a log scale.
    if e is None or not math.isfinite(e):
        return "#888888"
    t = (math.log10(max(e, 1e-3)) + 3) / (math.log10(0.3) + 3)
    t = min(max(t, 0.0), 1.0)
    return "#%02x%02x40" % (int(40 + 200 * t), int(200 - 160 * t))


cell, left, top, gap = 34, 70, 40, 40
cols = len(losses) * len(delays)
width = left + len(scenarios) * (cols * cell + gap) + 20
height = top + len(rates) * cell + 90
svg = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif" font-size="11">',
       f'<rect width="{width}" height="{height}" fill="white"/>']
for k, sc in enumerate(scenarios):
    x0 = left + k * (cols * cell + gap)
    svg.append(f'<text x="{x0}" y="20" font-size="13">{sc}: e_λ rel mean (✗ not sound)</text>')
    for i, rate in enumerate(rates):
        y = top + i * cell
        if k == 0:
            svg.append(f'<text x="{left - 8}" y="{y + cell / 2 + 4}" text-anchor="end">{rate} Hz</text>')
        for j, (l, d) in enumerate((l, d) for l in losses for d in delays):
            x = x0 + j * cell
            r = at.get((sc, rate, l, d))
            e = None if r is None else r["e_lambda_rel_mean"]
            svg.append(f'<rect x="{x}" y="{y}" width="{cell - 2}" height="{cell - 2}" fill="{colour(e)}"/>')
            if r is not None and not r["sound"]:
                svg.append(f'<text x="{x + cell / 2 - 1}" y="{y + cell / 2 + 5}" text-anchor="middle" font-size="16" fill="white">✗</text>')
    for j, (l, d) in enumerate((l, d) for l in losses for d in delays):
        x = x0 + j * cell + cell / 2
        y = top + len(rates) * cell + 12
        svg.append(f'<text x="{x}" y="{y}" text-anchor="middle">{1000 * d:.0f}</text>')
    for li, l in enumerate(losses):
        x = x0 + (li * len(delays) + len(delays) / 2) * cell
        svg.append(f'<text x="{x}" y="{top + len(rates) * cell + 28}" text-anchor="middle">loss {100 * l:.0f} %</text>')
    svg.append(f'<text x="{x0}" y="{top + len(rates) * cell + 46}">delay, ms (jitter half of it); bursts of 3</text>')
legend_y = top + len(rates) * cell + 62
for n, e in enumerate([0.001, 0.003, 0.01, 0.03, 0.1, 0.3]):
    x = left + n * 70
    svg.append(f'<rect x="{x}" y="{legend_y}" width="14" height="14" fill="{colour(e)}"/>')
    svg.append(f'<text x="{x + 18}" y="{legend_y + 11}">{100 * e:g} %</text>')
svg.append("</svg>")
(out / "sweep.svg").write_text("\n".join(svg) + "\n")
print((out / "sweep.md").read_text())
