#!/usr/bin/env python3
"""Cell centres of a segmented Drosophila wing imaginal disc, as the x,y CSV that
`tissue.centres_file` reads (issue 19 item 2: a tissue from a real segmented image).

    python3 wing_disc.py data_cell_geometry_wd_1.csv > wing_disc_wd1.csv

The input is `data/data_cell_geometry_wd_1.csv` of github.com/fberkemeier/MultiLayer-NotchDelta
(commit 6cc0289, MIT licence, see README.md here): one row per segmented cell and depth
layer, with its area and centroid in pixels. This keeps layer 0 (the apical surface,
where the junctions and the purse string are), drops the cells the image border cuts to
less than 0.3 of the median area, puts the origin at the centroid of the kept cells, so
that the default wound at (0, 0) lies mid-disc, and scales lengths so that the median
distance from a centre to its nearest neighbour is 1, the spacing of the lattice tissues.
"""
import csv
import math
import statistics
import sys


def centres(path):
    rows = [r for r in csv.DictReader(open(path)) if r["frame"] == "0" and float(r["area"]) > 0]
    median = statistics.median(float(r["area"]) for r in rows)
    pts = [(float(r["centroid_x"]), float(r["centroid_y"])) for r in rows
           if float(r["area"]) >= 0.3 * median]
    cx = sum(p[0] for p in pts) / len(pts)
    cy = sum(p[1] for p in pts) / len(pts)
    nearest = statistics.median(min(math.dist(p, q) for q in pts if q is not p) for p in pts)
    return [((x - cx) / nearest, (y - cy) / nearest) for x, y in pts]


if __name__ == "__main__":
    print("x,y")
    for x, y in centres(sys.argv[1]):
        print(f"{x:.9f},{y:.9f}")
