#!/usr/bin/env python3
"""Issue 20, session 16: every reading of the sweeps in this folder against issue 20's
targets, under both normalisations of A(t) (docs/REPRODUCTION.md, "Session 16").

    python3 examples/studies/issue20/tabulate.py out/issue20 [data/wing_disc_wound_area.csv]

Reads each run folder's summary.toml and timeseries.csv (standard library only). The
normalisation changes no run (protocol.normalisation), so both readings of A(t) come
from one run: A/A(t_ab) ("opened") and A/(ablated cells' area) ("cells").
"""
import csv
import glob
import os
import sys
import tomllib

T_C = 240.0
TARGETS = {"fig6a": 75.0 * 60.0, "fig6e": 21.0 * 60.0}


def run_figures(d):
    with open(os.path.join(d, "summary.toml"), "rb") as f:
        s = tomllib.load(f)["result"]
    rows = []
    with open(os.path.join(d, "timeseries.csv")) as f:
        for r in csv.DictReader(f):
            if r["phase"] != "precondition":
                rows.append((float(r["time_s"]), float(r["wound_area"])))
    a_ab, cells = s["wound_area_at_ablation"], s["ablated_cells_area"]
    return s, rows, a_ab, cells


def area_at(rows, t, closed):
    """A at time t (linear between rows); 0 after closure; the last row after a stall."""
    if t > rows[-1][0]:
        return 0.0 if closed else rows[-1][1]
    for (t0, a0), (t1, a1) in zip(rows, rows[1:]):
        if t0 <= t <= t1:
            return a0 + (a1 - a0) * (t - t0) / (t1 - t0)
    return rows[0][1]


def rms_to_data(rows, closed, ref, data):
    if not data:
        return float("nan")
    d = [(area_at(rows, 60.0 * tm, closed) / ref - v) ** 2 for tm, v in data if tm <= 60]
    return (sum(d) / len(d)) ** 0.5


def main():
    root = sys.argv[1]
    data = []
    if len(sys.argv) > 2:
        with open(sys.argv[2]) as f:
            data = [(float(r["time_min"]), float(r["area_percent"]) / 100.0)
                    for r in csv.DictReader(f)]
    out = []
    for sweep in sorted(glob.glob(os.path.join(root, "*", "sweep.csv"))):
        name = os.path.basename(os.path.dirname(sweep))
        case, net = name.split("_", 1)
        with open(sweep) as f:
            for r in csv.DictReader(f):
                d = os.path.join(os.path.dirname(sweep), r["dir"])
                key = {k: v for k, v in r.items() if "." in k}
                rec = dict(case=case, net=net, status=r["status"], reason=r["reason"], **key)
                if not os.path.exists(os.path.join(d, "summary.toml")):
                    out.append(rec)
                    continue
                s, rows, a_ab, cells = run_figures(d)
                closed = s["closed"]
                peak, peak_t = s["peak_recoil"], s["peak_recoil_time_s"]
                # peak_recoil is in the run's own normalisation: back to A itself.
                peak_a = peak * s["wound_area_reference"]
                a60 = area_at(rows, 3600.0, closed)
                rec.update(
                    closed=closed, t_close=s.get("closure_time_s"), stop=s["stop_reason"],
                    a_ab=a_ab, cells=cells, peak_open=peak_a / a_ab, peak_cells=peak_a / cells,
                    peak_t=peak_t, a60_open=a60 / a_ab, a60_cells=a60 / cells,
                    rms_open=rms_to_data(rows, closed, a_ab, data),
                    rms_cells=rms_to_data(rows, closed, cells, data),
                    a_end_open=rows[-1][1] / a_ab, t_end=rows[-1][0], wall=r["wall_s"],
                    n_remodel=s["n_remodel"], max_dA=s["max_area_change"])
                out.append(rec)
    w = csv.writer(sys.stdout)
    cols = ["case", "net", "wound.radius", "material.bar_energy", "status", "closed",
            "t_close", "a_end_open", "t_end", "a_ab", "cells", "peak_open", "peak_cells",
            "peak_t", "a60_open", "a60_cells", "rms_open", "rms_cells", "n_remodel",
            "max_dA", "wall", "stop"]
    w.writerow(cols)
    for rec in out:
        w.writerow([rec.get(c, "") for c in cols])


if __name__ == "__main__":
    main()
