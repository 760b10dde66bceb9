#!/usr/bin/env python3
"""A refined map against the full grid it refines.

usage: scripts/refine-validation.py FULL/results.csv REFINED/results.csv X Y LEVELS [BY]

X and Y are the two refined axis columns (e.g. rudder aileron_right... as written in
results.csv), BY the column that separates the maps (e.g. cg_x). Replays the refinement on
the refined rows (a cell is split where its corner runs' modes differ) and gives every finest
cell of the full grid the refined map's label: the set of modes of the smallest refined cell
that holds it. Prints the share of finest cells whose label equals the full grid's (the set
of modes at its own four corners), and the runs of each.
"""
import csv
import sys
from collections import defaultdict

full_csv, ref_csv, X, Y, L = sys.argv[1:6]
BY = sys.argv[6] if len(sys.argv) > 6 else None
L = int(L)


def load(p):
    pts = defaultdict(list)
    n = 0
    for r in csv.DictReader(open(p)):
        key = (r[BY] if BY else "", float(r[X]), float(r[Y]))
        pts[key].append(r["mode"])
        n += 1
    return pts, n


full, n_full = load(full_csv)
ref, n_ref = load(ref_csv)
maps = sorted({k[0] for k in full})
xs = sorted({k[1] for k in full})
ys = sorted({k[2] for k in full})
S = 1 << L
same = total = mixed = 0
for m in maps:
    def modes(pts, i, j):
        return pts.get((m, xs[i], ys[j]))

    label = {}

    def walk(i0, j0, h):
        corners = [(i0 + a, j0 + b) for a in (0, h) for b in (0, h)]
        runs = [modes(ref, i, j) for i, j in corners]
        if any(r is None for r in runs):
            raise SystemExit(f"refined map lacks a corner of the cell at {m} {xs[i0]} {ys[j0]}")
        ms = set(x for r in runs for x in r)
        if len(ms) > 1 and h > 1:
            for a in (0, h // 2):
                for b in (0, h // 2):
                    walk(i0 + a, j0 + b, h // 2)
            return
        for a in range(h):
            for b in range(h):
                label[(i0 + a, j0 + b)] = ms

    for i0 in range(0, len(xs) - 1, S):
        for j0 in range(0, len(ys) - 1, S):
            walk(i0, j0, S)
    for (i, j), lab in label.items():
        truth = set(x for c in [(i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1)]
                    for x in modes(full, *c))
        total += 1
        same += lab == truth
        mixed += len(truth) > 1
print(f"finest cells {total}: refined label equals the full grid's in {same} "
      f"({100 * same / total:.2f}%); {100 * mixed / total:.1f}% of them hold more than one "
      f"mode; runs: full {n_full}, refined {n_ref} ({n_full / n_ref:.2f}x fewer)")
