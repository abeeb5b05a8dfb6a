"""Benchmark peer for K4: runs pyoptflow's HornSchunck (the pip package, as shipped) on two
frames written by `daa bench` and saves its flow for comparison.

usage: python pyoptflow_hs.py DIR ALPHA NITER REPEAT
DIR holds i1.npy and i2.npy (float32, f(I) units); writes u.npy, v.npy (float32) and prints
one JSON line: the seconds of each HornSchunck call (loading and saving not counted).
"""
import json
import sys
import time
from pathlib import Path

import numpy as np
import scipy
import pyoptflow
from pyoptflow import HornSchunck


def main() -> None:
    folder = Path(sys.argv[1])
    alpha = float(sys.argv[2])
    niter = int(sys.argv[3])
    repeat = max(1, int(sys.argv[4]))
    im1 = np.load(folder / "i1.npy")
    im2 = np.load(folder / "i2.npy")
    seconds = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        u, v = HornSchunck(im1, im2, alpha=alpha, Niter=niter)
        seconds.append(time.perf_counter() - t0)
    np.save(folder / "u.npy", np.ascontiguousarray(u, dtype=np.float32))
    np.save(folder / "v.npy", np.ascontiguousarray(v, dtype=np.float32))
    print(json.dumps({"seconds": seconds, "pyoptflow": pyoptflow.__version__,
                      "numpy": np.__version__, "scipy": scipy.__version__,
                      "python": sys.version.split()[0], "dtype": str(u.dtype)}))


if __name__ == "__main__":
    main()
