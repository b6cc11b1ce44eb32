#!/usr/bin/env python3
"""Runs `raycaster bench --embree` and embree-bench on the same meshes,
alternately, and prints one Markdown table: Mrays/s of both and their ratio
per mode and thread count, build times, the share of pixels whose primary
hits agree (scripts/compare_hits.py's rule), and the peak resident memory
of `raycaster render` against `embree-bench --modes primary-1ray`.

Each side runs `--rounds` times, the two alternating, and each keeps its
best rate per mode (each run is itself a best of 5): a pass of both takes
a few seconds on bunny, and this shared host's speed drifts by 20 % over
minutes, so one pass of each compares two different machines. The table
gives the ratio of the bests and the range of the ratios of the rounds.

Usage: scripts/mesh_vs_embree.py EMBREE_BENCH RAYCASTER MESH... [--size 512] [--rounds 5]
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))


def lines(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{r.stderr}")
    out = {}
    for l in r.stdout.splitlines():
        if l.startswith("mode="):
            kv = dict(x.split("=", 1) for x in l.split())
            out[(kv["mode"], int(kv["threads"]))] = kv
    return out


def peak_kb(cmd):
    r = subprocess.run(["/usr/bin/time", "-f", "PEAK %M"] + cmd, capture_output=True, text=True)
    m = re.search(r"PEAK (\d+)", r.stderr)
    return int(m.group(1)) if m else float("nan")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("embree")
    ap.add_argument("raycaster")
    ap.add_argument("meshes", nargs="+")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args()
    size = ["--width", str(a.size), "--height", str(a.size)]
    print("| mesh | threads | mode | ours Mrays/s | Embree Mrays/s | ratio | rounds' ratios | build ms ours / Embree |")
    print("|---|---:|---|---:|---:|---:|---:|---:|")
    notes = []
    with tempfile.TemporaryDirectory() as tmp:
        for mesh in a.meshes:
            e_dump, o_dump = os.path.join(tmp, "e.bin"), os.path.join(tmp, "o.bin")
            rounds = []
            for _ in range(max(1, a.rounds)):
                theirs = lines([a.embree] + size + ["--modes", "primary-1ray,incoherent-1ray", "--dump", e_dump, mesh])
                ours = lines([a.raycaster, "bench", "--embree"] + size + ["--dump", o_dump, mesh])
                rounds.append((ours, theirs))
            name = os.path.basename(mesh)

            def best(side, key):
                runs = [r[side][key] for r in rounds if key in r[side]]
                return max(runs, key=lambda kv: float(kv["mrays_per_s"])) if runs else None

            for key in sorted(rounds[0][0], key=lambda k: (k[1], k[0])):
                o, e = best(0, key), best(1, key)
                if not e:
                    continue
                ratio = float(o["mrays_per_s"]) / float(e["mrays_per_s"])
                each = [float(r[0][key]["mrays_per_s"]) / float(r[1][key]["mrays_per_s"]) for r in rounds if key in r[1]]
                spread = f"{min(each):.2f}–{max(each):.2f}"
                print(f"| {name} | {key[1]} | {key[0]} | {o['mrays_per_s']} | {e['mrays_per_s']} | {ratio:.2f} | {spread} | {o['build_ms']} / {e['build_ms']} |")
                if o["hits"] != e["hits"]:
                    notes.append(f"{name} {key}: hits {o['hits']} (ours) vs {e['hits']} (Embree)")
            agree = subprocess.run([sys.executable, os.path.join(HERE, "compare_hits.py"), o_dump, e_dump], capture_output=True, text=True).stdout.strip().splitlines()[-1]
            ours_kb = peak_kb([a.raycaster, "render", mesh, "-o", os.path.join(tmp, "x.png"), "--quiet"] + size)
            theirs_kb = peak_kb([a.embree, "--modes", "primary-1ray", "--reps", "1"] + size + [mesh])
            notes.append(f"{name}: {agree}; peak memory render {ours_kb / 1024:.0f} MB vs Embree {theirs_kb / 1024:.0f} MB ({ours_kb / theirs_kb:.2f}x)")
    print()
    for n in notes:
        print("- " + n)


if __name__ == "__main__":
    main()
