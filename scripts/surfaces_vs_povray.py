#!/usr/bin/env python3
"""Times `raycaster render` against POV-Ray 3.7 on the surface catalogue of
issue 7 (examples/surfaces, written by scripts/make_surface_scenes.py).

Usage: scripts/surfaces_vs_povray.py [--reps N] [--dir examples/surfaces]
                                     [--images DIR] [--no-bench] [--check]

For each scene (quadrics, tori, superquadrics, teapots, implicits) the two
renderers run alternately, N times each, at 1024 x 1024 with 1 sample per
pixel: `raycaster render X.toml --width 1024 --height 1024` and POV-Ray with
`+W1024 +H1024 -A -D +WT2` (2 threads, as many as raycaster uses on a 2-core
machine). The best wall time of each whole process (parse and build
included) is kept. Prints a Markdown table; the last images of both are left
in --images (default: a new temporary folder) for comparison.

Then, unless --no-bench, `raycaster bench` measures Mrays/s on each scene and
on its sphere twin: the same grid, lights, materials and ray depth with every
object replaced by a sphere of radius 0.8 (before the scene's scale), made
here with make_surface_scenes.py's own layout. The ratio to the twin is the
cost of the surface's intersection against the sphere's.

--check only renders each POV-Ray scene once and says whether it takes at
least 3 s (issue 7 asks for scenes that heavy).
"""
import argparse
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile

SCENES = ["quadrics", "tori", "superquadrics", "teapots", "implicits"]
HERE = os.path.dirname(os.path.abspath(__file__))


def sibling(name):
    """The module scripts/NAME.py (these scripts are not a package)."""
    spec = importlib.util.spec_from_file_location(name, os.path.join(HERE, name + ".py"))
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m


# The whole-process timer of the SPD comparison, so both time alike.
wall = sibling("spd_vs_povray").wall


def load_avg():
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def pov_cmd(scene_dir, name, out):
    return ["povray", f"+I{os.path.join(scene_dir, name + '.pov')}", f"+O{out}", "+FN",
            "+W1024", "+H1024", "-A", "-D", "+WT2"]


def ours_cmd(rc, scene_dir, name, out):
    return [rc, "render", os.path.join(scene_dir, name + ".toml"), "--width", "1024", "--height", "1024",
            "-o", out, "--quiet"]


def sphere_twin(name, out_dir):
    """Writes NAME-spheres.toml: NAME's layout with spheres in place of its objects."""
    m = sibling("make_surface_scenes")
    m.GRID, m.SPACING, m.SIZE, lights, m.REFLECT = m.LAYOUT[name]
    m.LIGHTS = m.ALL_LIGHTS[:lights]
    body = ""
    for _, _, x, z in m.grid():
        body += m.toml_object("sphere", [("center", "[0, 0, 0]"), ("radius", 0.8)],
                              [f"{{ translate = {m.toml_vec((x, 0, z))} }}"])
    path = os.path.join(out_dir, name + "-spheres.toml")
    with open(path, "w") as f:
        f.write(m.header_toml(name + "-spheres") + body)
    return path


def bench(rc, path, size, reps):
    """{(mode, threads): Mrays/s} from `raycaster bench`."""
    r = subprocess.run([rc, "bench", path, "--width", str(size), "--height", str(size), "--reps", str(reps)],
                       capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"bench failed on {path}:\n{r.stderr}")
    out = {}
    for line in r.stdout.splitlines():
        m = re.match(r"mode=(\w+) threads=(\d+) .*mrays_per_s=([\d.]+)", line)
        if m:
            out[(m.group(1), int(m.group(2)))] = float(m.group(3))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dir", default=os.path.join(HERE, "..", "examples", "surfaces"))
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--raycaster", default="target/release/raycaster")
    ap.add_argument("--images", default=None, help="folder for the last images of both renderers")
    ap.add_argument("--no-bench", action="store_true")
    ap.add_argument("--bench-size", type=int, default=256, help="image side of the `raycaster bench` runs")
    ap.add_argument("--bench-reps", type=int, default=3)
    ap.add_argument("--check", action="store_true", help="only check that each POV-Ray scene takes >= 3 s")
    ap.add_argument("--scenes", default=",".join(SCENES))
    a = ap.parse_args()
    rc = os.path.abspath(a.raycaster)
    scene_dir = os.path.abspath(a.dir)
    scenes = a.scenes.split(",")
    if not shutil.which("povray"):
        sys.exit("povray not found: apt-get install povray")
    images = a.images or tempfile.mkdtemp(prefix="surfaces-vs-povray-")
    os.makedirs(images, exist_ok=True)
    print(f"load average before: {load_avg()}", file=sys.stderr)
    if a.check:
        for s in scenes:
            t = wall(pov_cmd(scene_dir, s, os.path.join(images, s + "-pov.png")))
            print(f"{s}: POV-Ray {t:.2f} s {'ok' if t >= 3 else 'UNDER 3 s'}", flush=True)
        print(f"load average after: {load_avg()}", file=sys.stderr)
        return
    if not os.access(rc, os.X_OK):
        sys.exit(f"{rc} not found: cargo build --release")
    rows = []
    for s in scenes:
        ours, theirs = [], []
        for _ in range(a.reps):
            ours.append(wall(ours_cmd(rc, scene_dir, s, os.path.join(images, s + ".png"))))
            theirs.append(wall(pov_cmd(scene_dir, s, os.path.join(images, s + "-pov.png"))))
        rows.append((s, min(ours), min(theirs)))
        print(f"{s}: raycaster {min(ours):.2f} s, POV-Ray {min(theirs):.2f} s "
              f"(all: {' '.join(f'{t:.2f}' for t in ours)} / {' '.join(f'{t:.2f}' for t in theirs)})",
              file=sys.stderr, flush=True)
    print(f"load average after the renders: {load_avg()}", file=sys.stderr)
    print(f"images in {images}", file=sys.stderr)
    print("| scene | raycaster (s) | POV-Ray 3.7 (s) | ratio | target (≤ 1/3) |")
    print("|---|---:|---:|---:|---|")
    for s, o, p in rows:
        print(f"| {s} | {o:.2f} | {p:.2f} | {o / p:.2f} | {'met' if o <= p / 3 else 'not met'} |")
    if a.no_bench:
        return
    print()
    print(f"`raycaster bench` at {a.bench_size} x {a.bench_size}, best of {a.bench_reps}; the sphere twin is "
          "the same layout with spheres.")
    print()
    print("| scene | primary Mrays/s (1 / 2 threads) | shadow Mrays/s (1 thread) | sphere twin primary (1 / 2) "
          "| sphere twin shadow (1) | primary vs sphere (1 thread) |")
    print("|---|---:|---:|---:|---:|---:|")
    twin_dir = tempfile.mkdtemp(prefix="surfaces-twins-")
    for s in scenes:
        b = bench(rc, os.path.join(scene_dir, s + ".toml"), a.bench_size, a.bench_reps)
        t = bench(rc, sphere_twin(s, twin_dir), a.bench_size, a.bench_reps)
        p1, p2, sh = b.get(("primary", 1), 0), b.get(("primary", 2), 0), b.get(("shadow", 1), 0)
        q1, q2, qs = t.get(("primary", 1), 0), t.get(("primary", 2), 0), t.get(("shadow", 1), 0)
        print(f"| {s} | {p1:.2f} / {p2:.2f} | {sh:.2f} | {q1:.2f} / {q2:.2f} | {qs:.2f} | "
              f"{p1 / q1 if q1 else float('nan'):.3f} |", flush=True)
    print(f"load average after the benches: {load_avg()}", file=sys.stderr)


if __name__ == "__main__":
    main()
