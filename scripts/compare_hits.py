#!/usr/bin/env python3
"""Compares two per-pixel hit dumps in embree-bench's EMBDUMP1 format
(`embree-bench --dump` and `raycaster bench --embree --dump`): the share of
pixels that agree on hit or miss, on the primitive, and on t within a
relative tolerance.

Usage: scripts/compare_hits.py OURS.bin EMBREE.bin [--rel 1e-4]
No dependencies beyond Python 3.
"""
import argparse
import struct
import sys


def read(path):
    b = open(path, "rb").read()
    if b[:8] != b"EMBDUMP1":
        sys.exit(f"{path}: not an EMBDUMP1 file")
    w, h = struct.unpack_from("<II", b, 8)
    if len(b) != 16 + 20 * w * h:
        sys.exit(f"{path}: {len(b)} bytes, expected {16 + 20 * w * h} for {w}x{h}")
    return w, h, [struct.unpack_from("<IfIff", b, 16 + 20 * i) for i in range(w * h)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("ours")
    ap.add_argument("theirs")
    ap.add_argument("--rel", type=float, default=1e-4)
    a = ap.parse_args()
    w, h, ours = read(a.ours)
    w2, h2, theirs = read(a.theirs)
    if (w, h) != (w2, h2):
        sys.exit(f"sizes differ: {w}x{h} and {w2}x{h2}")
    n = w * h
    hit_miss = prim = t_ok = agree = 0
    for o, e in zip(ours, theirs):
        same_hit = o[0] == e[0]
        hit_miss += same_hit
        if not same_hit:
            continue
        if not o[0]:
            prim += 1
            t_ok += 1
            agree += 1
            continue
        p = o[2] == e[2]
        t = abs(o[1] - e[1]) <= a.rel * max(abs(e[1]), 1e-30)
        prim += p
        t_ok += t
        agree += p and t
    pct = lambda k: f"{100.0 * k / n:.3f} %"
    print(f"pixels={n} hits_ours={sum(o[0] for o in ours)} hits_theirs={sum(e[0] for e in theirs)}")
    print(f"hit/miss agree: {pct(hit_miss)}; same prim: {pct(prim)}; t within {a.rel:g}: {pct(t_ok)}; all three: {pct(agree)}")


if __name__ == "__main__":
    main()
