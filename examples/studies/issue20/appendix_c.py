#!/usr/bin/env python3
"""Issue 20, session 16: Appendix C's recoil directions under both normalisations.

    python3 examples/studies/issue20/appendix_c.py out/issue20/appc_<tag>

Each run folder (one parameter of Table 1 changed, protocol.t_end = 240 s) gives A(t_ab),
the ablated cells' area and A(t) at 30 / 100 / 240 s; A/A(t_ab) and A/(ablated cells)."""
import csv
import os
import sys
import tomllib

root = sys.argv[1]
print("run,A_ab,A_cells,A_ab/A_cells,open30,open100,open240,cells30,cells100,cells240")
for name in sorted(os.listdir(root)):
    d = os.path.join(root, name)
    if not os.path.isfile(os.path.join(d, "summary.toml")):
        continue
    with open(os.path.join(d, "summary.toml"), "rb") as f:
        s = tomllib.load(f)["result"]
    a = {}
    with open(os.path.join(d, "timeseries.csv")) as f:
        for r in csv.DictReader(f):
            if r["phase"] != "precondition":
                a[round(float(r["time_s"]))] = float(r["wound_area"])
    ab, cells = s["wound_area_at_ablation"], s["ablated_cells_area"]
    row = [name, f"{ab:.4f}", f"{cells:.4f}", f"{ab / cells:.4f}"]
    row += [f"{a[t] / ab:.4f}" for t in (30, 100, 240)]
    row += [f"{a[t] / cells:.4f}" for t in (30, 100, 240)]
    print(",".join(row))
