#!/usr/bin/env python3
"""Writes the sphere-cloud benchmark scene of issue 8 with a fixed seed: N
random spheres in a 20^3 box, radii 0.01-0.05, as a binary little-endian
PLY point cloud (x y z radius red green blue, for `type = "spheres"`), a
TOML scene that renders it, and the same spheres as NFF (for embree-bench).

Usage: scripts/make_spheres.py OUT_DIR [--count 1000000] [--seed 1]
"""
import argparse
import os
import random
import struct


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--count", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    rng = random.Random(a.seed)
    name = f"spheres-{a.count}"
    ply = os.path.join(a.out, name + ".ply")
    nff = os.path.join(a.out, name + ".nff")
    with open(ply, "wb") as p, open(nff, "w") as f:
        p.write(
            (
                "ply\nformat binary_little_endian 1.0\n"
                f"element vertex {a.count}\n"
                "property float x\nproperty float y\nproperty float z\nproperty float radius\n"
                "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
            ).encode()
        )
        f.write("v\nfrom 10 10 45\nat 10 10 10\nup 0 1 0\nangle 40\nhither 0.01\nresolution 512 512\n")
        f.write("b 0.1 0.1 0.2\nl 40 50 60\nf 0.8 0.6 0.3 0.7 0.3 20 0 1\n")
        for _ in range(a.count):
            x, y, z = (rng.uniform(0, 20) for _ in range(3))
            r = rng.uniform(0.01, 0.05)
            col = [rng.randrange(64, 256) for _ in range(3)]
            p.write(struct.pack("<ffffBBB", x, y, z, r, *col))
            f.write(f"s {x:.6f} {y:.6f} {z:.6f} {r:.6f}\n")
    with open(os.path.join(a.out, name + ".toml"), "w") as t:
        t.write(
            "[camera]\neye = [10.0, 10.0, 45.0]\nlook_at = [10.0, 10.0, 10.0]\nfov = 40.0\n"
            "[image]\nwidth = 512\nheight = 512\nbackground = [0.1, 0.1, 0.2]\n"
            "[materials.grain]\nambient = 0.2\ndiffuse = 0.8\nspecular = 0.3\nshininess = 20.0\n"
            "[[lights]]\ntype = \"point\"\nposition = [40.0, 50.0, 60.0]\n"
            f"[[objects]]\ntype = \"spheres\"\nfile = \"{name}.ply\"\nmaterial = \"grain\"\n"
        )
    print(ply, nff)


if __name__ == "__main__":
    main()
