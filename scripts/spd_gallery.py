#!/usr/bin/env python3
"""Renders the SPD standard scenes with raycaster and POV-Ray and writes one
small side-by-side PNG per scene (raycaster left, POV-Ray right) into
docs/images/spd/. Needs povray and Pillow.

Usage: scripts/spd_gallery.py SHARED_SCENES_DIR [--size 200]
"""
import argparse
import os
import subprocess
import tempfile

from PIL import Image, ImageDraw

SCENES = ["balls", "gears", "jacks", "lattice", "mount", "rings", "shells", "sombrero", "teapot", "tetra", "tree"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("shared")
    ap.add_argument("--size", type=int, default=200)
    ap.add_argument("--raycaster", default="target/release/raycaster")
    ap.add_argument("--out", default="docs/images/spd")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    std = os.path.join(a.shared, "spd-standard")
    tmp = tempfile.mkdtemp()
    for s in SCENES:
        ours = os.path.join(tmp, s + ".png")
        pov = os.path.join(tmp, s + "-pov.png")
        subprocess.run([os.path.abspath(a.raycaster), "render", os.path.join(std, s + ".nff"), "-o", ours,
                        "--width", "512", "--height", "512", "--quiet"], check=True)
        subprocess.run(["povray", f"+I{s}.pov", f"+O{pov}", "+FN", "+W512", "+H512", "-A", "-D", "+WT2"],
                       cwd=os.path.join(std, "pov"), check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        n = a.size
        pair = Image.new("RGB", (2 * n + 4, n), (255, 255, 255))
        for k, path in enumerate([ours, pov]):
            pair.paste(Image.open(path).convert("RGB").resize((n, n), Image.LANCZOS), (k * (n + 4), 0))
        d = ImageDraw.Draw(pair)
        for k, label in enumerate(["raycaster", "POV-Ray 3.7"]):
            d.text((k * (n + 4) + 4, n - 14), label, fill=(255, 255, 255))
        pair.save(os.path.join(a.out, s + ".png"), optimize=True)
        print(s)


if __name__ == "__main__":
    main()
