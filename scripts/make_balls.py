#!/usr/bin/env python3
"""Writes the SPD `balls` scene (a sphereflake) at size 3 from size 4.

A sphereflake's level-k spheres do not depend on the deeper levels, so the
flake of size s is the standard flake (size 4) without the spheres of the
levels below s. This script keeps the spheres of the top `size` levels of
spd-standard/balls.nff, in file order, checks that the same rule reproduces
spd/balls-1.nff and spd/balls-2.nff exactly, and prints the scene. Used for
the balls-3 point of the scaling series, which the shared folder lacks.

Usage: scripts/make_balls.py SHARED_SCENES_DIR SIZE > balls-SIZE.nff
"""
import sys


def spheres_up_to(path, size):
    """The file's lines, without spheres of radius below level `size`."""
    out, radii = [], []
    for line in open(path):
        t = line.split()
        if t and t[0] == "s":
            radii.append(float(t[4]))
    levels = sorted(set(radii), reverse=True)
    keep = set(levels[: size + 1])
    for line in open(path):
        t = line.split()
        if not (t and t[0] == "s" and float(t[4]) not in keep):
            out.append(line)
    return out


def main():
    shared, size = sys.argv[1], int(sys.argv[2])
    std = f"{shared}/spd-standard/balls.nff"
    for k in (1, 2):
        want = open(f"{shared}/spd/balls-{k}.nff").readlines()
        assert spheres_up_to(std, k) == want, f"the rule does not reproduce balls-{k}.nff"
    lines = spheres_up_to(std, size)
    sys.stdout.write("".join(lines))
    n = sum(1 for line in lines if line.startswith("s "))
    print(f"# balls size {size}: {n} spheres (the rule reproduces balls-1 and balls-2 exactly)", file=sys.stderr)


if __name__ == "__main__":
    main()
