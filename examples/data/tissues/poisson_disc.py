#!/usr/bin/env python3
"""A disordered tissue for the stress matrix (issue 19 item 2): cell centres as a Poisson-disc
point set (Bridson's algorithm) in a disc, written as the x,y CSV `tissue.centres_file` reads.

    python3 poisson_disc.py RADIUS MIN_DISTANCE SEED > centres.csv

Python's `random` (Mersenne Twister) with a fixed seed gives the same set on every
platform, so the committed file can be regenerated exactly. No two centres are closer than
MIN_DISTANCE, and every point of the disc is within 2·MIN_DISTANCE of a centre, so the
cells are of one size up to a factor of about 2 in area, with no lattice order at all.
"""
import math
import random
import sys


def poisson_disc(radius, d, seed, tries=30):
    rng = random.Random(seed)
    cell = d / math.sqrt(2.0)
    n = int(math.ceil(2.0 * radius / cell)) + 1
    grid = {}
    def key(p):
        return (int((p[0] + radius) // cell), int((p[1] + radius) // cell))
    def fits(p):
        if math.hypot(*p) > radius:
            return False
        gx, gy = key(p)
        for i in range(gx - 2, gx + 3):
            for j in range(gy - 2, gy + 3):
                q = grid.get((i, j))
                if q is not None and math.hypot(p[0] - q[0], p[1] - q[1]) < d:
                    return False
        return True
    first = (0.0, 0.0)
    points, active = [first], [first]
    grid[key(first)] = first
    while active:
        k = rng.randrange(len(active))
        base = active[k]
        for _ in range(tries):
            a = rng.uniform(0.0, 2.0 * math.pi)
            r = d * math.sqrt(rng.uniform(1.0, 4.0))
            p = (base[0] + r * math.cos(a), base[1] + r * math.sin(a))
            if fits(p):
                points.append(p)
                active.append(p)
                grid[key(p)] = p
                break
        else:
            active[k] = active[-1]
            active.pop()
    return points


def main():
    radius, d, seed = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
    print("x,y")
    for x, y in poisson_disc(radius, d, seed):
        print(f"{x:.12g},{y:.12g}")


if __name__ == "__main__":
    main()
