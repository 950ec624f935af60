#!/usr/bin/env python3
"""mc_ref_bioimage.py - reference multicut solve with bioimage-cpp (PyPI), for bench_solver.sh.

Usage: mc_ref_bioimage.py INSTANCE [--threads N] [--plain] [--reps R]
  INSTANCE   plain multicut instance (line 1 "n m", then "u v cost"; .gz read through gzip)
  --threads  decomposer threads (default 2)
  --plain    GAEC + KL on the whole graph (no decomposition; one thread)
  --reps R   solve R times in this process, print every run (default 1)

The parsed instance is cached beside it as INSTANCE.npz (reused when present).
Prints one line per run: "objective=<sum of cut costs> time_ms=<optimize() wall time>".
Only optimize() is timed (not loading or graph building). Parallel edges' costs are summed.
"""
import argparse
import gzip
import sys
import time

import numpy as np


def load(path):
    cache = path + ".npz"
    try:
        z = np.load(cache)
        return int(z["n"]), z["u"], z["v"], z["c"]
    except (OSError, KeyError, ValueError):
        pass
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt") as f:
        head = f.readline().split()
        n, m = int(head[0]), int(head[1])
        data = np.loadtxt(f, dtype=np.float64, ndmin=2, comments="#")
    if data.shape[0] != m:
        sys.exit(f"mc_ref_bioimage.py: error: {path}: header says {m} edges, read {data.shape[0]}")
    u, v, c = data[:, 0].astype(np.uint64), data[:, 1].astype(np.uint64), data[:, 2].copy()
    try:
        with open(cache, "wb") as f:
            np.savez(f, n=n, u=u, v=v, c=c)
    except OSError:
        pass
    return n, u, v, c


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("instance")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--plain", action="store_true")
    ap.add_argument("--reps", type=int, default=1)
    a = ap.parse_args()
    from bioimage_cpp.graph import undirected_graph
    from bioimage_cpp.graph import multicut as mc

    n, u, v, c = load(a.instance)
    keep = u != v
    u, v, c = u[keep], v[keep], c[keep]
    g = undirected_graph(n)
    uv = np.stack([np.minimum(u, v), np.maximum(u, v)], axis=1)
    ids = np.asarray(g.insert_edges(uv), dtype=np.int64)
    costs = np.zeros(g.number_of_edges, dtype=np.float64)
    np.add.at(costs, ids, c)
    for _ in range(a.reps):
        obj = mc.MulticutObjective(g, costs)
        if a.plain:
            solver = mc.KernighanLinMulticut()
        else:
            solver = mc.MulticutDecomposer(mc.KernighanLinMulticut(), number_of_threads=a.threads)
        t0 = time.perf_counter()
        labels = solver.optimize(obj)
        dt = (time.perf_counter() - t0) * 1e3
        print(f"objective={obj.energy(labels):.6f} time_ms={dt:.1f}", flush=True)


if __name__ == "__main__":
    main()
