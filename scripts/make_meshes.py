#!/usr/bin/env python3
"""Writes the large test meshes of the mesh benchmarks as OBJ files, with
fixed seeds: a geodesic sphere (an octahedron subdivided to about 1 M
triangles), a ~1 M-triangle quad heightfield, and a soup of 200 k random
triangles.

Usage: scripts/make_meshes.py OUT_DIR [--levels 8] [--grid 708] [--soup 200000]
"""
import argparse
import math
import os
import random


def sphere(path, levels):
    pos = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
    tris = [(0, 2, 4), (2, 1, 4), (1, 3, 4), (3, 0, 4), (2, 0, 5), (1, 2, 5), (3, 1, 5), (0, 3, 5)]
    for _ in range(levels):
        mids = {}

        def mid(a, b):
            k = (min(a, b), max(a, b))
            if k not in mids:
                p, q = pos[a], pos[b]
                m = [(p[i] + q[i]) / 2 for i in range(3)]
                n = math.sqrt(sum(c * c for c in m))
                pos.append(tuple(c / n for c in m))
                mids[k] = len(pos) - 1
            return mids[k]

        nxt = []
        for a, b, c in tris:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nxt += [(a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)]
        tris = nxt
    with open(path, "w") as f:
        f.writelines(f"v {x:.7g} {y:.7g} {z:.7g}\n" for x, y, z in pos)
        f.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in tris)
    return len(tris)


def heightfield(path, n):
    with open(path, "w") as f:
        for j in range(n + 1):
            for i in range(n + 1):
                x, z = i / n * 10 - 5, j / n * 10 - 5
                y = 0.5 * math.sin(1.7 * x) * math.cos(1.3 * z) + 0.2 * math.sin(5 * x + 3 * z)
                f.write(f"v {x:.7g} {y:.7g} {z:.7g}\n")
        for j in range(n):
            for i in range(n):
                a = j * (n + 1) + i + 1
                f.write(f"f {a} {a + 1} {a + n + 2} {a + n + 1}\n")
    return 2 * n * n


def soup(path, count):
    rng = random.Random(1)
    with open(path, "w") as f:
        for _ in range(count):
            c = [rng.uniform(-5, 5) for _ in range(3)]
            for _ in range(3):
                f.write("v %.7g %.7g %.7g\n" % tuple(c[i] + rng.uniform(-0.15, 0.15) for i in range(3)))
        for k in range(count):
            f.write(f"f {3 * k + 1} {3 * k + 2} {3 * k + 3}\n")
    return count


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--levels", type=int, default=8)
    ap.add_argument("--grid", type=int, default=708)
    ap.add_argument("--soup", type=int, default=200000)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    print("sphere", sphere(os.path.join(a.out, "sphere-1m.obj"), a.levels))
    print("heightfield", heightfield(os.path.join(a.out, "heightfield-1m.obj"), a.grid))
    print("soup", soup(os.path.join(a.out, "soup-200k.obj"), a.soup))


if __name__ == "__main__":
    main()
