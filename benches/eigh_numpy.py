#!/usr/bin/env python3
"""numpy.linalg.eigh (LAPACK dsyevd) on the Hessian written by benches/modes.rs.

Usage: eigh_numpy.py MATRIX.npy [--repeats R] [--eigenvalues FAER_EIGENVALUES.npy]

Prints one line `numpy_eigh_seconds <median> <min> threads=<OPENBLAS_NUM_THREADS> numpy=<version>`
and, when the faer eigenvalues are given, `max_eigenvalue_difference <value>`. The BLAS thread
count is whatever the environment sets (the bench runs it with 1 and with 2 threads).
"""
import argparse
import os
import time

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("matrix")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--eigenvalues")
    args = ap.parse_args()
    h = np.load(args.matrix)
    assert h.shape[0] == h.shape[1], h.shape
    np.linalg.eigh(h[:64, :64])  # load LAPACK before timing
    times = []
    w = None
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        w, v = np.linalg.eigh(h)
        times.append(time.perf_counter() - t0)
    times.sort()
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "default")
    print(
        f"numpy_eigh_seconds {times[len(times) // 2]:.4f} {times[0]:.4f} "
        f"threads={threads} numpy={np.__version__} n={h.shape[0]}"
    )
    if args.eigenvalues:
        wf = np.load(args.eigenvalues)
        print(f"max_eigenvalue_difference {np.max(np.abs(np.sort(wf) - w)):.3e}")


if __name__ == "__main__":
    main()
