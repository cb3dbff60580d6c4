#!/usr/bin/env python3
"""The estimate and its certificate over `swarm batch` suites, side by side: soundness, its coverage
(|λ̂7 − λ7| ≤ b at the logged agent-instants, per run and weighted by team size: every
run lasts as long and logs as often, so that is the share of the suite's instants), how
loose it is (the median over runs of each run's median bound / error) and the e_λ aims.

    scripts/certificate-table.py LABEL=SUITE_DIR [LABEL=SUITE_DIR ...]
    scripts/certificate-table.py --runs LABEL=DIR [LABEL=DIR ...]

Only the scenarios every suite ran are compared. With --runs, each DIR holds `swarm sim`
run directories (one scenario over seeds, say): a line per DIR, and one per run."""
import json
import statistics
import sys


def converged(rs):
    """`, latest s[, never N]` of the runs' e_lambda_converged_s (null: never under 5 %);
    nothing for a suite from before the figure."""
    if "e_lambda_converged_s" not in rs[0]:
        return ""
    known = [r["e_lambda_converged_s"] for r in rs if r["e_lambda_converged_s"] is not None]
    never = len(rs) - len(known)
    latest = f"{max(known):.2f} s" if known else "none"
    return f", {latest}" + (f", never {never}" if never else "")


def known(rs, key):
    """The runs' `key` where they have it (a diverged run has no figures)."""
    return [r[key] for r in rs if r.get(key) is not None]


def meets(r):
    """Whether a run meets the e_λ aims (a run without the figures does not)."""
    mean, p95 = r.get("e_lambda_rel_mean"), r.get("e_lambda_rel_p95")
    return mean is not None and p95 is not None and mean <= 0.02 and p95 <= 0.05


def rows(suite_dir):
    with open(f"{suite_dir}/suite_summary.json") as f:
        return {r["name"]: r for r in json.load(f)["rows"]}


def runs(args):
    import glob
    import os
    print("| | sound | λ7 min / λmin per run | e_λ rel mean per run (mean) | oscillation median, worst | coverage per run |")
    print("|---|---|---|---|---|---|")
    for arg in args:
        label, directory = arg.split("=", 1)
        found = []
        for path in glob.glob(f"{directory}/*/summary.json"):
            with open(path) as f:
                found.append((os.path.basename(os.path.dirname(path)), json.load(f)))
        found.sort(key=lambda x: (len(x[0]), x[0]))
        js = [j for _, j in found]
        margins = ", ".join(f"{j['lambda7_min'] / j['lambda_min']:.2f}" for j in js)
        errors = ", ".join(f"{100 * j['e_lambda_rel_mean']:.1f}" for j in js)
        mean_error = 100 * statistics.mean(j["e_lambda_rel_mean"] for j in js)
        coverage = ", ".join(f"{100 * j['certificate_coverage']:.1f}" for j in js)
        print(
            f"| {label} | {sum(not j['failures'] for j in js)} / {len(js)} | {margins} "
            f"| {errors} ({mean_error:.2f} %) "
            f"| {max(j['oscillation_median'] for j in js):.4f} | {coverage} |"
        )


def main(args):
    if args[:1] == ["--runs"]:
        return runs(args[1:])
    if not args or any("=" not in a for a in args):
        sys.exit(__doc__)
    suites = [(a.split("=", 1)[0], rows(a.split("=", 1)[1])) for a in args]
    names = sorted(set.intersection(*(set(s) for _, s in suites)))
    print(f"{len(names)} scenarios\n")
    print("| | sound | worst λ7 min / λmin | worst oscillation | coverage: per run mean, "
          "weighted by n, lowest | runs under 99 % | bound / error: median of run medians, "
          "p90 | meet e_λ aims | e_λ rel mean: mean over runs, worst | worst e_λ rel p95 |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for label, suite in suites:
        rs = [suite[k] for k in names]
        cov = known(rs, "certificate_coverage")
        ratio = sorted(known(rs, "certificate_ratio_median"))
        covered = [r for r in rs if r.get("certificate_coverage") is not None]
        weighted = sum(r["certificate_coverage"] * r["n"] for r in covered) / sum(
            r["n"] for r in covered
        )
        aims = sum(meets(r) for r in rs)
        print(
            f"| {label} | {sum(r['status'] == 'sound' for r in rs)} / {len(rs)} "
            f"| {min(known(rs, 'lambda7_min_over_min')):.3f} "
            f"| {max(known(rs, 'oscillation_median')):.4f} "
            f"| {100 * statistics.mean(cov):.2f} %, {100 * weighted:.2f} %, {100 * min(cov):.1f} % "
            f"| {sum(c < 0.99 for c in cov)} "
            f"| {statistics.median(ratio):.2f}, {ratio[int(0.9 * len(ratio))]:.1f} "
            f"| {aims} / {len(rs)} "
            f"| {100 * statistics.mean(known(rs, 'e_lambda_rel_mean')):.2f} %, "
            f"{100 * max(known(rs, 'e_lambda_rel_mean')):.2f} % "
            f"| {100 * max(known(rs, 'e_lambda_rel_p95')):.1f} % |"
        )
    print("\nBy team size: e_λ aims met, e_λ rel mean (mean over runs), worst e_λ rel p95, coverage "
          "(mean over runs), the latest e_λ under 5 % (s; never: how many runs)\n")
    sizes = sorted({suites[0][1][k]["n"] for k in names})
    print("| robots | " + " | ".join(label for label, _ in suites) + " |")
    print("|---|" + "---|" * len(suites))
    for n in sizes:
        cells = []
        for _, suite in suites:
            rs = [suite[k] for k in names if suite[k]["n"] == n]
            aims = sum(meets(r) for r in rs)
            cells.append(
                f"{aims} / {len(rs)}, {100 * statistics.mean(known(rs, 'e_lambda_rel_mean')):.2f} %, "
                f"{100 * max(known(rs, 'e_lambda_rel_p95')):.1f} %, "
                f"{100 * statistics.mean(known(rs, 'certificate_coverage')):.2f} %"
                + converged(rs)
            )
        print(f"| {n} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
