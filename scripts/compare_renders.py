#!/usr/bin/env python3
"""Renders the SPD scenes with two raycaster binaries and reports, per scene,
the largest difference between the two PNGs in 8-bit levels and how many
pixels differ at all.

Usage: scripts/compare_renders.py OLD_BINARY NEW_BINARY SCENES_DIR [--size 512]

Needs Pillow and NumPy (`pip install pillow numpy`). Used to check that a
change to the integrator moves no SPD image by more than it should.
"""
import argparse
import pathlib
import subprocess
import sys
import tempfile

import numpy as np
from PIL import Image


def render(binary, scene, out, size):
    cmd = [binary, "render", str(scene), "-o", str(out), "--width", str(size), "--height", str(size), "--quiet"]
    r = subprocess.run(cmd, stderr=subprocess.PIPE)
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{r.stderr.decode(errors='replace')}")
    return np.asarray(Image.open(out).convert("RGB"), dtype=np.int16)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("scenes")
    ap.add_argument("--size", type=int, default=512)
    a = ap.parse_args()
    print("| scene | largest change (8-bit levels) | pixels changed |")
    print("|---|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for scene in sorted(pathlib.Path(a.scenes).glob("*.nff")):
            old = render(a.old, scene, pathlib.Path(tmp) / "old.png", a.size)
            new = render(a.new, scene, pathlib.Path(tmp) / "new.png", a.size)
            d = np.abs(old - new)
            changed = int((d.max(axis=2) > 0).sum())
            print(f"| {scene.stem} | {int(d.max())} | {changed} |")


if __name__ == "__main__":
    main()
