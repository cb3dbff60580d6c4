#!/usr/bin/env python3
"""Markdown tables of one or more suite runs (`swarm batch DIR`), side by side.

Usage: scripts/suite-table.py LABEL=SUITE_DIR[+SUITE_DIR...] [LABEL=... ...]

For every grouping (team family, team size, operator motion, room) one table: a row per
group, and for each suite its sound count, worst lambda7 min / lambda_min and worst
oscillation median. Reads only each directory's suite_summary.json; scenarios a suite
stopped or did not start are left out (their count is what a cell's "of" says).
"""
import json
import signal
import sys

# Piped into head: end quietly when the reader closes the pipe.
signal.signal(signal.SIGPIPE, signal.SIG_DFL)


def load(arg):
    """LABEL=DIR, or LABEL=DIR1+DIR2 for one suite run in parts (their rows merged)."""
    label, _, paths = arg.partition("=")
    if not paths:
        sys.exit(f"suite-table: {arg!r}: expected LABEL=SUITE_DIR")
    parts = []
    for path in paths.split("+"):
        with open(f"{path}/suite_summary.json") as f:
            parts.append(json.load(f))
    # A scenario a part stopped or never started (a suite run in parts, or cut short) is
    # left out: it has no figures. A later part's row of the same scenario wins.
    by_name = {}
    for r in (r for p in parts for r in p["rows"]):
        if r["status"] not in ("not_started", "stopped"):
            by_name[r["name"]] = r
    rows = list(by_name.values())

    def worst(key, pick):
        values = [r[key] for r in rows if r[key] is not None]
        return pick(values) if values else None

    return label, {
        "scenarios": len(rows),
        "sound": sum(r["status"] == "sound" for r in rows),
        "worst_lambda7_min_over_min": worst("lambda7_min_over_min", min),
        "worst_oscillation_median": worst("oscillation_median", max),
        "worst_e_lambda_rel_mean": worst("e_lambda_rel_mean", max),
        "rows": rows,
    }


def fmt(x, digits):
    return "–" if x is None else f"{x:.{digits}f}"


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    suites = [load(a) for a in sys.argv[1:]]
    for label, s in suites:
        print(
            f"- **{label}**: {s['sound']} of {s['scenarios']} sound; worst λ7 min / λmin "
            f"{fmt(s['worst_lambda7_min_over_min'], 3)}, worst oscillation median "
            f"{fmt(s['worst_oscillation_median'], 4)}, worst e_λ rel mean "
            f"{fmt(100 * s['worst_e_lambda_rel_mean'] if s['worst_e_lambda_rel_mean'] is not None else None, 1)} %"
        )
    print()
    for key, title in [("family", "team family"), ("n", "robots"), ("motion", "operators"), ("room", "room")]:
        groups = sorted({r[key] for _, s in suites for r in s["rows"]}, key=lambda g: (isinstance(g, str), g))
        header = f"| {title} | " + " | ".join(f"{label}: sound, λ7 min/λmin, osc." for label, _ in suites) + " |"
        print(header)
        print("|---|" + "---|" * len(suites))
        for g in groups:
            cells = []
            for _, s in suites:
                rows = [r for r in s["rows"] if r[key] == g]
                sound = sum(r["status"] == "sound" for r in rows)
                ratios = [r["lambda7_min_over_min"] for r in rows if r["lambda7_min_over_min"] is not None]
                osc = [r["oscillation_median"] for r in rows if r["oscillation_median"] is not None]
                cells.append(
                    f"{sound}/{len(rows)}, {fmt(min(ratios) if ratios else None, 2)}, "
                    f"{fmt(max(osc) if osc else None, 3)}"
                )
            print(f"| {g} | " + " | ".join(cells) + " |")
        print()
    failed = [(label, r) for label, s in suites for r in s["rows"] if r["status"] != "sound"]
    if failed:
        print("Not sound:")
        print()
        for label, r in failed:
            print(
                f"- {label}: {r['name']} — {r['status']} {', '.join(r['failures'])} "
                f"(λ7 min / λmin {fmt(r['lambda7_min_over_min'], 3)}, e_λ rel mean "
                f"{fmt(100 * r['e_lambda_rel_mean'] if r['e_lambda_rel_mean'] is not None else None, 1)} %)"
            )


if __name__ == "__main__":
    main()
