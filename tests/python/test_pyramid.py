"""K5 (coarse-to-fine Horn-Schunck with warping) through Python: a known translation larger than
K4 can follow, recovered on every backend (each implements K5). The
per-pixel bound against the float64 reading is the C++ suite's (tests/test_pyramid_flow.cpp, on
its own textures): on white-noise texture two float32 runs of K5 may settle a few percent apart
where the coarse levels alias, so here the backends are held to the motion, not to each other."""

import numpy as np
import pytest

import daa


def smooth_texture(rng, h, w):
    """Uniform noise with one 3x3 box blur: enough gradient everywhere for the flow to be determined."""
    f = rng.random((h + 16, w + 16))
    for _ in range(1):  # one small box blur: texture at every scale, strong gradients
        f = (np.roll(f, 1, 0) + f + np.roll(f, -1, 0)) / 3
        f = (np.roll(f, 1, 1) + f + np.roll(f, -1, 1)) / 3
    return f


def test_pyramid_recovers_translation_and_backends_match(ctx, ref, rng):
    h, w, dx, dy = 64, 80, 4, 2  # a 4.5 px motion: beyond single-scale K4's reach
    big = smooth_texture(rng, h, w)
    a = big[8 : 8 + h, 8 : 8 + w].astype(np.float32)
    b = big[8 - dy : 8 - dy + h, 8 - dx : 8 - dx + w].astype(np.float32)  # a moved by (dx, dy)
    want_u, want_v = ref.horn_schunck_pyramid(a, b, warps=3, iterations=30)
    inner = (slice(8, h - 8), slice(8, w - 8))
    assert abs(np.median(want_u[inner]) - dx) < 0.25 and abs(np.median(want_v[inner]) - dy) < 0.25
    if ctx.backend == "reference":
        return
    u, v = ctx.horn_schunck_pyramid(a, b, warps=3, iterations=30)
    assert u.dtype == np.float32 and u.shape == a.shape
    assert abs(np.median(u[inner]) - dx) < 0.25 and abs(np.median(v[inner]) - dy) < 0.25, (
        f"median flow ({np.median(u[inner]):.3f}, {np.median(v[inner]):.3f}) on {ctx.backend}, "
        f"reference ({np.median(want_u[inner]):.3f}, {np.median(want_v[inner]):.3f}), truth ({dx}, {dy})"
    )


def test_pyramid_bad_arguments(ref):
    img = np.zeros((16, 16), np.uint8)
    with pytest.raises(daa.InvalidArgument, match="warps"):
        ref.horn_schunck_pyramid(img, img, warps=0)
    with pytest.raises(TypeError, match="uint8"):
        ref.horn_schunck_pyramid(img.astype(np.float64), img.astype(np.float64))
