"""Fits τ = C / (ε_w − ε*) to the closed runs of an `epimech sweep` of purse_string.eps_w
against one other key (examples/closure_law/*.toml), one fit per value of that key.

τ = t_closure − t_c. The fit is least squares of 1/τ against ε_w, which is linear under
the law, over the runs with ε_w ≥ 2.7 when there are three or more (nearer the threshold
closure is slower than the law, docs/REPRODUCTION.md "Session 10"), else over all closed
runs. Needs Python ≥ 3.11 (tomllib) and nothing else.

    python3 examples/closure_law/fit.py out/closure_law/eps_w_by_k_d
"""
import glob
import os
import re
import sys
import tomllib
from collections import defaultdict

T_C = 240.0


def closed_runs(folder):
    columns = defaultdict(list)
    for run in sorted(glob.glob(os.path.join(folder, "[0-9]*_*"))):
        summary = os.path.join(run, "summary.toml")
        if not os.path.exists(summary):
            continue
        with open(summary, "rb") as f:
            result = tomllib.load(f)["result"]
        keys = dict(p.split("=") for p in re.sub(r"^\d+_", "", os.path.basename(run)).split(","))
        eps_w = float(keys.pop("purse_string.eps_w"))
        if result["closed"]:
            columns[tuple(sorted(keys.items()))].append((eps_w, result["closure_time_s"] - T_C))
    return columns


def fit(points):
    xs = [e for e, _ in points]
    ys = [1.0 / tau for _, tau in points]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
    c = 1.0 / slope
    eps_star = mx - my / slope
    return c, eps_star


def main(folders):
    for folder in folders:
        for column, points in sorted(closed_runs(folder).items()):
            points.sort()
            far = [p for p in points if p[0] >= 2.7]
            used = far if len(far) >= 3 else points
            if len(used) < 2:
                print(folder, column, "fewer than two closed runs")
                continue
            c, eps_star = fit(used)
            worst = max(abs(c / (e - eps_star) - tau) / tau for e, tau in used)
            cells = " ".join(f"{e:g}: {tau:.0f} ({c / (e - eps_star):.0f})" for e, tau in points)
            print(f"{folder} {dict(column)}: C = {c:.0f} s, eps* = {eps_star:.3f}, "
                  f"worst relative error {worst:.3f} over eps_w >= {used[0][0]:g}; "
                  f"tau measured (law): {cells}")


if __name__ == "__main__":
    main(sys.argv[1:])
