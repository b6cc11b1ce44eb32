#!/usr/bin/env python3
"""Times `raycaster render` against POV-Ray 3.7 on the SPD scenes, side by side.

Usage: scripts/spd_vs_povray.py SHARED_SCENES_DIR [--reps N] [--out docs/performance-data.json]

SHARED_SCENES_DIR is the folder holding spd/ and spd-standard/ (with pov/).
For every standard scene the two renderers run alternately, N times each,
at 512 x 512, 1 sample per pixel, the recursion NFF asks for, and POV-Ray with
`+W512 +H512 -A -D +WT2` (2 threads, as many as raycaster uses on a 2-core
machine). The best wall time of each is kept (the whole process, parse and
build included). Then the balls series (sizes 1, 2, 3, 4) is timed the same
way for the scaling figure. Prints a Markdown table and writes the raw
figures as JSON; with matplotlib installed, also a plot of time against
scene size.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

SCENES = ["balls", "gears", "jacks", "lattice", "mount", "rings", "shells", "sombrero", "teapot", "tetra", "tree"]


def wall(cmd, cwd=None):
    t = time.perf_counter()
    r = subprocess.run(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    dt = time.perf_counter() - t
    if r.returncode != 0:
        sys.exit(f"failed ({r.returncode}): {' '.join(cmd)}\n{r.stderr.decode(errors='replace')}")
    return dt


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("shared")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--raycaster", default="target/release/raycaster")
    ap.add_argument("--out", default="docs/performance-data.json")
    ap.add_argument("--plot", default="docs/images/balls-scaling.svg")
    a = ap.parse_args()
    rc = os.path.abspath(a.raycaster)
    std = os.path.join(a.shared, "spd-standard")
    pov_dir = os.path.join(std, "pov")
    if not shutil.which("povray"):
        sys.exit("povray not found: apt-get install povray")
    tmp = tempfile.mkdtemp()
    rows = []
    for s in SCENES:
        ours, theirs = [], []
        for _ in range(a.reps):
            ours.append(wall([rc, "render", os.path.join(std, s + ".nff"), "-o", os.path.join(tmp, s + ".png"),
                              "--width", "512", "--height", "512", "--quiet"]))
            theirs.append(wall(["povray", f"+I{s}.pov", f"+O{os.path.join(tmp, s + '-pov.png')}", "+FN",
                                "+W512", "+H512", "-A", "-D", "+WT2"], cwd=pov_dir))
        rows.append({"scene": s, "raycaster_s": min(ours), "povray_s": min(theirs)})
        r = rows[-1]
        print(f"{s}: raycaster {r['raycaster_s']:.3f} s, POV-Ray {r['povray_s']:.3f} s, "
              f"ratio {r['raycaster_s'] / r['povray_s']:.3f}", file=sys.stderr)
    series = []
    # balls-3 is not in the shared folder: derive it from the standard size
    # (scripts/make_balls.py checks the rule against balls-1 and balls-2).
    b3 = os.path.join(tmp, "balls-3.nff")
    with open(b3, "w") as f:
        subprocess.run([sys.executable, os.path.join(os.path.dirname(__file__), "make_balls.py"), a.shared, "3"],
                       stdout=f, check=True)
    balls = [(1, os.path.join(a.shared, "spd/balls-1.nff"), 10), (2, os.path.join(a.shared, "spd/balls-2.nff"), 91),
             (3, b3, 820), (4, os.path.join(std, "balls.nff"), 7381)]
    for size, path, spheres in balls:
        t = min(wall([rc, "render", path, "-o", os.path.join(tmp, "b.png"), "--width", "512", "--height", "512",
                      "--quiet"]) for _ in range(a.reps))
        series.append({"size": size, "spheres": spheres, "raycaster_s": t})
        print(f"balls size {size} ({spheres} spheres): {t:.3f} s", file=sys.stderr)
    data = {"scenes": rows, "balls": series, "reps": a.reps,
            "machine": os.uname().machine, "cpus": os.cpu_count()}
    with open(a.out, "w") as f:
        json.dump(data, f, indent=1)
    print("| scene | raycaster (s) | POV-Ray 3.7 (s) | ratio |")
    print("|---|---:|---:|---:|")
    for r in rows:
        print(f"| {r['scene']} | {r['raycaster_s']:.3f} | {r['povray_s']:.3f} | {r['raycaster_s'] / r['povray_s']:.3f} |")
    print()
    print("| balls size | spheres | raycaster (s) | vs size 1 |")
    print("|---|---:|---:|---:|")
    for b in series:
        print(f"| {b['size']} | {b['spheres']} | {b['raycaster_s']:.3f} | {b['raycaster_s'] / series[0]['raycaster_s']:.2f}x |")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(5, 3.2))
        ax.semilogx([b["spheres"] + 1 for b in series], [b["raycaster_s"] for b in series], "o-", label="raycaster")
        ax.set_xlabel("primitives (spheres + floor), log scale")
        ax.set_ylabel("wall time, s (512x512)")
        ax.set_ylim(bottom=0)
        ax.set_title("SPD balls, sizes " + ", ".join(str(b["size"]) for b in series))
        ax.grid(True, alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(a.plot)
    except ImportError:
        print("matplotlib not installed: no plot", file=sys.stderr)


if __name__ == "__main__":
    main()
