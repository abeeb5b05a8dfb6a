"""The GIL is released while a kernel runs: another Python thread makes progress meanwhile,
and two contexts on two threads give exactly what they give one after the other."""

import threading
import time

import numpy as np

import daa
from conftest import random_image


def test_gil_is_released_during_a_kernel(rng):
    ctx = daa.Context("reference")
    i1, i2 = random_image(rng, np.float32, 256, 256), random_image(rng, np.float32, 256, 256)
    inside, done = threading.Event(), threading.Event()

    def work():
        inside.set()
        ctx.horn_schunck(i1, i2, iterations=300, variant="jacobi")
        done.set()

    t = threading.Thread(target=work)
    t.start()
    inside.wait()
    ticks = 0
    while not done.is_set():  # counts only while the worker is inside the call (or about to be)
        ticks += 1
        time.sleep(0)
    t.join()
    # With the GIL held for the whole call this loop would run a handful of times (switch
    # interval 5 ms); released, it spins through the call (> 0.1 s on any machine).
    assert ticks > 1000, f"main thread ran {ticks} iterations while the kernel ran"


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
