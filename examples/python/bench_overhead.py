#!/usr/bin/env python3
"""Per-call overhead of the Python package: K1 (morph, w = 2) on a 4 MP frame through
`ctx.morph(img)` against the same call from C++, as `daa bench` times it (round trip:
upload, K1, download of both maps). Measured, never asserted.

    python examples/python/bench_overhead.py [--daa build/daa] [--backends reference,opencl]
        [--types u8] [--repetitions 15]

The C++ side reuses its device images and host buffers across repetitions; ctx.morph makes
new ones every call (what a Python caller gets), so the difference is the whole cost of the
Python path: argument checks, view creation, allocation of the device images and of the two
numpy outputs, and the GIL hand-off.
"""

import argparse
import json
import os
import statistics
import subprocess
import tempfile
import time

import numpy as np

import daa

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))


def cpp_round_trip(tool, backend, type_, reps):
    """Median round trip of `daa bench` for 4 MP K1, and the frame size it used."""
    with tempfile.TemporaryDirectory() as out:
        p = subprocess.run([tool, "bench", "--kernels", "morph", "--backends", backend, "--sizes", "4", "--types",
                            type_, "--peers", "none", "--repetitions", str(reps), "--stream-frames", "0", "--out", out],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if p.returncode != 0:
            raise SystemExit(f"{tool} bench failed:\n{p.stderr}")
        with open(os.path.join(out, "results.json")) as f:
            doc = json.load(f)
    r = next(r for r in doc["records"] if r["kernel"] == "morph" and r["backend"] == backend and r["status"] == "ok")
    return (r["round_trip_ms"]["median"], r["round_trip_ms"]["min"]), r["width"], r["height"]


def python_round_trip(ctx, img, reps):
    ctx.morph(img)  # first call: lazy builds, page faults
    ctx.morph(img)
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        ctx.morph(img, w=2)
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times), min(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--daa", default=os.path.join(ROOT, "build", "daa"), help="the daa tool (default build/daa)")
    ap.add_argument("--backends", default=",".join(b["name"] for b in daa.backends() if b["available"]))
    ap.add_argument("--types", default="u8")
    ap.add_argument("--repetitions", type=int, default=15)
    args = ap.parse_args()
    dtypes = {"u8": np.uint8, "u16": np.uint16, "f32": np.float32}
    # median and best of the repetitions: on a loaded machine the best is the cleaner reading
    print("| backend | type | size | C++ round trip ms (median / best) | Python ctx.morph ms (median / best) |"
          " overhead (median / best) |")
    print("|---|---|---|---:|---:|---:|")
    for backend in args.backends.split(","):
        for t in args.types.split(","):
            cpp_ms, w, h = cpp_round_trip(args.daa, backend, t, args.repetitions)
            scene = daa.synthesize(w, h, dtype=dtypes[t], seed=1, frames=1)
            py_ms = python_round_trip(daa.Context(backend), scene.frames[0], args.repetitions)
            over = [100 * (p / c - 1) for p, c in zip(py_ms, cpp_ms)]
            print(f"| {backend} | {t} | {w}x{h} | {cpp_ms[0]:.2f} / {cpp_ms[1]:.2f} | {py_ms[0]:.2f} / {py_ms[1]:.2f} |"
                  f" {over[0]:+.1f} % / {over[1]:+.1f} % |", flush=True)


if __name__ == "__main__":
    main()
