#!/usr/bin/env python3
"""Writes the large test meshes of the mesh benchmarks as OBJ files, with
fixed seeds: a closed UV sphere of 998 000 triangles, a ~1 M-triangle quad
heightfield, and a soup of 200 k random triangles.

Usage: scripts/make_meshes.py OUT_DIR [--slices 1000] [--stacks 500] [--grid 708] [--soup 200000]
"""
import argparse
import math
import os
import random


def sphere(path, slices, stacks):
    """A closed UV sphere of radius 1: 2 * slices * (stacks - 1) triangles."""
    with open(path, "w") as f:
        f.write("v 0 1 0\n")
        for j in range(1, stacks):
            theta = math.pi * j / stacks
            for i in range(slices):
                phi = 2 * math.pi * i / slices
                f.write(f"v {math.sin(theta) * math.cos(phi):.7g} {math.cos(theta):.7g} {math.sin(theta) * math.sin(phi):.7g}\n")
        f.write("v 0 -1 0\n")
        ring = lambda j, i: 2 + (j - 1) * slices + i % slices
        bottom = 2 + (stacks - 1) * slices
        for i in range(slices):
            f.write(f"f 1 {ring(1, i + 1)} {ring(1, i)}\n")
        for j in range(1, stacks - 1):
            for i in range(slices):
                a, b, c, d = ring(j, i), ring(j, i + 1), ring(j + 1, i + 1), ring(j + 1, i)
                f.write(f"f {a} {b} {c} {d}\n")
        for i in range(slices):
            f.write(f"f {bottom} {ring(stacks - 1, i)} {ring(stacks - 1, i + 1)}\n")
    return 2 * slices * (stacks - 1)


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
    ap.add_argument("--slices", type=int, default=1000)
    ap.add_argument("--stacks", type=int, default=500)
    ap.add_argument("--grid", type=int, default=708)
    ap.add_argument("--soup", type=int, default=200000)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    print("sphere", sphere(os.path.join(a.out, "sphere-1m.obj"), a.slices, a.stacks))
    print("heightfield", heightfield(os.path.join(a.out, "heightfield-1m.obj"), a.grid))
    print("soup", soup(os.path.join(a.out, "soup-200k.obj"), a.soup))


if __name__ == "__main__":
    main()
