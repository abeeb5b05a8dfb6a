"""The GIL is released while a kernel runs: another Python thread makes progress meanwhile,
and two contexts on two threads give exactly what they give one after the other."""

import threading
import time

import numpy as np

import daa
from conftest import random_image


def test_gil_is_released_during_a_kernel(rng):
    """The main thread keeps running Python throughout a kernel call on another thread. With
    the GIL held, it could run only at the call's two ends (a switch interval, 5 ms, each):
    ticks in at most the first and last of ten time bins of the call."""
    ctx = daa.Context("reference")
    i1, i2 = random_image(rng, np.float32, 256, 256), random_image(rng, np.float32, 256, 256)
    span = []

    def work():
        t0 = time.perf_counter()
        ctx.horn_schunck(i1, i2, iterations=400, variant="jacobi")
        span.extend([t0, time.perf_counter()])

    t = threading.Thread(target=work)
    ticks = []
    t.start()
    while t.is_alive():
        ticks.append(time.perf_counter())
        time.sleep(0)
    t.join()
    t0, t1 = span
    assert t1 - t0 > 0.05, f"the call took {t1 - t0:.3f} s, too short to tell"
    bins = {int(10 * (x - t0) / (t1 - t0)) for x in ticks if t0 < x < t1}
    assert len(bins) >= 5, f"main thread ran in {sorted(bins)} of 10 bins of a {t1 - t0:.3f} s call"


def test_two_contexts_on_two_threads(backend, rng):
    a = [random_image(rng, np.uint16, 512, 640) for _ in range(2)]
    serial = [daa.Context(backend).horn_schunck(x, x[::-1], iterations=20) for x in a]
    ctxs = [daa.Context(backend), daa.Context(backend)]
    out = [None, None]
    errors = []

    def run(k):
        try:
            for _ in range(3):
                out[k] = ctxs[k].horn_schunck(a[k], a[k][::-1], iterations=20)
                b, d = ctxs[k].morph(a[k])
        except Exception as e:  # surfaced below
            errors.append(e)

    threads = [threading.Thread(target=run, args=(k,)) for k in range(2)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    wall = time.perf_counter() - t0
    assert not errors, errors
    for k in range(2):
        assert np.array_equal(out[k][0], serial[k][0]) and np.array_equal(out[k][1], serial[k][1])
    print(f"{backend}: two threads, 3 x (K4 + K1) each, {wall:.3f} s")


def test_one_context_shared_by_threads_is_serialised_not_corrupted(rng):
    ctx = daa.Context("reference")
    imgs = [random_image(rng, np.uint8, 200, 300) for _ in range(4)]
    want = [daa.Context("reference").morph(x) for x in imgs]
    got = [None] * 4
    threads = [threading.Thread(target=lambda k=k: got.__setitem__(k, ctx.morph(imgs[k]))) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for g, w in zip(got, want):
        assert np.array_equal(g[0], w[0]) and np.array_equal(g[1], w[1])
