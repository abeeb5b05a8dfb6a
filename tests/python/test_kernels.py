"""Every available backend against the reference through Python: K1 and K2 bit-exact, K3
within tests/test_fit.cpp's SSE contract, K4 within tests/test_horn_schunck.cpp's
tolerance, the pipeline equal to its kernels."""

import numpy as np
import pytest

import daa
from conftest import random_image

DTYPES = [np.uint8, np.uint16, np.float32]
SIZES = [(1, 1), (37, 1), (1, 53), (3, 5), (13, 17), (64, 64), (61, 127)]  # (height, width)
F32 = 2.0**-24


def scale_of(dtype):
    return {np.dtype(np.uint8): 255.0, np.dtype(np.uint16): 65535.0}.get(np.dtype(dtype), 1.0)


@pytest.mark.parametrize("dtype", DTYPES)
def test_morph_bit_exact(ctx, ref, rng, dtype):
    for h, w in SIZES:
        img = random_image(rng, dtype, h, w)
        for k in (1, 2, 4):
            got, want = ctx.morph(img, w=k), ref.morph(img, w=k)
            for g, e in zip(got, want):
                assert g.dtype == img.dtype and g.shape == img.shape
                assert np.array_equal(g, e), f"{h}x{w} w={k} {np.dtype(dtype).name}"


@pytest.mark.parametrize("dtype", DTYPES)
def test_select_bit_exact(ctx, ref, rng, dtype):
    for h, w in SIZES:
        img = random_image(rng, dtype, h, w)
        bright, dark = ref.morph(img, w=2)
        mask = np.where(rng.random((h, w)) < 0.8, 255, 0).astype(np.uint8)
        for m, pol in ((bright, "bright"), (dark, "dark")):
            for kw in (dict(threshold=0.02, radius=3), dict(threshold=0.0, radius=1, max_count=7)):
                got, want = ctx.select(m, polarity=pol, **kw), ref.select(m, polarity=pol, **kw)
                assert got.dtype.names == ("x", "y", "response")
                assert np.array_equal(got, want), f"{h}x{w} {pol} {kw}"
                assert np.array_equal(ctx.select(m, polarity=pol, mask=mask, **kw),
                                      ref.select(m, polarity=pol, mask=mask, **kw))


def test_select_respects_threshold_and_order(ref, rng):
    img = random_image(rng, np.uint8, 64, 64)
    bright, _ = ref.morph(img)
    c = ref.select(bright, threshold=0.1, radius=2)
    assert len(c) > 0 and (c["response"] > 0.1).all()
    assert np.allclose(c["response"], bright[c["y"], c["x"]] / 255.0)
    assert (np.diff(c["response"]) <= 0).all()  # SPEC order: response descending first


def window_energy(img, x, y, r):
    f = img.astype(np.float64) / scale_of(img.dtype)
    h, w = f.shape
    win = f[max(0, y - r):min(h, y + r + 1), max(0, x - r):min(w, x + r + 1)]
    return win.size, float(((win - win.mean()) ** 2).sum())


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("refine", [0, 3])
def test_fit_within_sse_contract(ctx, ref, rng, dtype, refine):
    """tests/test_fit.cpp compare(): same positions, finite descriptors, and the backend's SSE no
    worse than the reference's by more than SPEC's relative 1e-4 plus the float32 floor
    n (8 eps)^2 and the grid's rounding 8 eps sum Vc^2 (plus 1e-4 for its own SSE report)."""
    h, w = 61, 83
    img = random_image(rng, dtype, h, w)
    # smooth blobs on noise, so fits are meaningful
    yy, xx = np.mgrid[0:h, 0:w]
    f = img.astype(np.float64) / scale_of(dtype) * 0.1
    pts = [(0, 0), (w - 1, h - 1), (w - 1, 0), (0, h - 1)] + [(int(rng.integers(w)), int(rng.integers(h)))
                                                          for _ in range(40)]
    for x, y in pts[4:14]:
        f += 0.5 * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * 1.5**2))
    f = np.clip(f, 0, 1)
    img = (np.rint(f * scale_of(dtype)).astype(dtype) if dtype != np.float32 else f.astype(np.float32))
    for r in (3, 7):
        got, want = ctx.fit(img, pts, r=r, refine=refine), ref.fit(img, pts, r=r, refine=refine)
        assert np.array_equal(got["x"], want["x"]) and np.array_equal(got["y"], want["y"])
        assert np.isfinite(got["descriptor"]).all() and np.isfinite(got["sse"]).all()
        assert ((np.abs(got["u0"]) <= r) & (np.abs(got["v0"]) <= r)).all()
        for g, e in zip(got, want):
            n, energy = window_energy(img, int(e["x"]), int(e["y"]), r)
            floor = n * (8 * F32) ** 2
            bound = e["sse"] * (1 + 1e-4) + floor + 8 * F32 * energy + 1e-4 * g["sse"]
            assert g["sse"] <= bound, f"fit at ({e['x']}, {e['y']}) r={r}: sse {g['sse']} > {bound} (ref {e['sse']})"
        if ctx.backend == "reference":
            assert np.array_equal(got, want)


def test_fit_near_tie_centre(ctx, ref):
    """The inputs of seed 3851477420 (float32, refine 3), where two pixels of a window came
    within 1e-6 of the top |V - mu|: opencl searched both centres, the other won the grid by
    0.05 % of SSE and lost after the refinement by 1 %. Only f32 rounding (4 ulp) competes now."""
    test_fit_within_sse_contract(ctx, ref, np.random.default_rng(3851477420), np.float32, 3)


def pinned_gradients(i1, i2):
    """tests/test_horn_schunck.cpp gradients(): the 2x2x2 cube differences, replicate clamp."""
    s = scale_of(i1.dtype)
    a = np.pad(i1.astype(np.float64) / s, ((0, 1), (0, 1)), mode="edge")
    b = np.pad(i2.astype(np.float64) / s, ((0, 1), (0, 1)), mode="edge")
    ix = 0.25 * ((a[:-1, 1:] + a[1:, 1:] + b[:-1, 1:] + b[1:, 1:]) - (a[:-1, :-1] + a[1:, :-1] + b[:-1, :-1] + b[1:, :-1]))
    iy = 0.25 * ((a[1:, :-1] + a[1:, 1:] + b[1:, :-1] + b[1:, 1:]) - (a[:-1, :-1] + a[:-1, 1:] + b[:-1, :-1] + b[:-1, 1:]))
    return ix, iy


def flow_within_tolerance(got, want, i1, i2, alpha):
    """kRelL2Tol = 2e-5 over the components the data pin (|Ix|, |Iy| >= 5 alpha), kMaxAbsTol = 3.5e-3
    px over all, no non-finite values."""
    (gu, gv), (wu, wv) = got, want
    if not (np.isfinite(gu).all() and np.isfinite(gv).all()):
        return False, "non-finite flow"
    max_abs = max(np.abs(gu.astype(np.float64) - wu).max(), np.abs(gv.astype(np.float64) - wv).max())
    ix, iy = pinned_gradients(i1, i2)
    pu, pv = np.abs(ix) >= 5 * alpha, np.abs(iy) >= 5 * alpha
    num = ((gu[pu].astype(np.float64) - wu[pu]) ** 2).sum() + ((gv[pv].astype(np.float64) - wv[pv]) ** 2).sum()
    den = (wu[pu].astype(np.float64) ** 2).sum() + (wv[pv].astype(np.float64) ** 2).sum()
    rel = np.sqrt(num / den) if den > 0 else np.sqrt(num)
    return rel <= 2e-5 and max_abs <= 3.5e-3, f"rel_l2 {rel:.3g} max_abs {max_abs:.3g}"


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("variant", ["jacobi", "gauss_seidel", "sor"])
def test_horn_schunck_matches_reference(ctx, ref, rng, dtype, variant):
    for h, w in [(1, 53), (37, 1), (13, 17), (43, 61)]:
        i1, i2 = random_image(rng, dtype, h, w), random_image(rng, dtype, h, w)
        init_u = rng.uniform(-1, 1, (h, w)).astype(np.float32)
        init_v = rng.uniform(-1, 1, (h, w)).astype(np.float32)
        kw = dict(alpha=0.02, iterations=12, variant=variant, omega=1.7, init_u=init_u, init_v=init_v)
        got, want = ctx.horn_schunck(i1, i2, **kw), ref.horn_schunck(i1, i2, **kw)
        assert got[0].dtype == np.float32 and got[0].shape == (h, w)
        if ctx.backend == "reference":
            assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
        else:
            ok, what = flow_within_tolerance(got, want, i1, i2, 0.02)
            assert ok, f"{h}x{w} {variant}: {what}"


def test_flow_tolerance_check_can_fail(ref, rng):
    """The tolerance above rejects one sweep fewer and another scheme (as FlowTolerance does)."""
    i1, i2 = random_image(rng, np.float32, 43, 61), random_image(rng, np.float32, 43, 61)
    want = ref.horn_schunck(i1, i2, iterations=6, variant="jacobi")
    assert flow_within_tolerance(want, want, i1, i2, 0.02)[0]
    assert not flow_within_tolerance(ref.horn_schunck(i1, i2, iterations=5, variant="jacobi"), want, i1, i2, 0.02)[0]
    assert not flow_within_tolerance(ref.horn_schunck(i1, i2, iterations=6, variant="gauss_seidel"), want, i1, i2,
                                     0.02)[0]


def test_horn_schunck_recovers_a_shift(ref):
    """A smooth pattern shifted by 0.5 px in x gives u ~ 0.5 inside the frame."""
    yy, xx = np.mgrid[0:64, 0:64].astype(np.float64)
    pat = lambda dx: (0.5 + 0.25 * np.sin((xx - dx) / 5.0) * np.cos(yy / 7.0)).astype(np.float32)
    u, v = ref.horn_schunck(pat(0), pat(0.5), alpha=0.02, iterations=2000)
    inner = (slice(16, 48), slice(16, 48))
    assert abs(np.median(u[inner]) - 0.5) < 0.05 and abs(np.median(v[inner])) < 0.05


@pytest.mark.parametrize("dtype", DTYPES)
def test_pipeline_equals_its_kernels(ctx, rng, dtype):
    h, w = 61, 83
    img = random_image(rng, dtype, h, w)
    pipe = ctx.pipeline(w, h, dtype=dtype, threshold=0.05, radius=4, max_count=50)
    assert (pipe.width, pipe.height, pipe.dtype) == (w, h, np.dtype(dtype))
    res = pipe.run(img)
    bright, dark = ctx.morph(img)
    cb = ctx.select(bright, "bright", threshold=0.05, radius=4, max_count=50)
    cd = ctx.select(dark, "dark", threshold=0.05, radius=4, max_count=50)
    assert len(res) == len(cb) + len(cd)
    c = res.candidates
    assert np.array_equal(c["x"], np.concatenate([cb["x"], cd["x"]]))
    assert np.array_equal(c["y"], np.concatenate([cb["y"], cd["y"]]))
    assert np.array_equal(c["response"], np.concatenate([cb["response"], cd["response"]]))
    assert list(c["polarity"]) == [daa.BRIGHT] * len(cb) + [daa.DARK] * len(cd)
    fits = ctx.fit(img, c)
    assert np.array_equal(res.fits, fits)
    assert set(res.times) == {"upload_ms", "morph_ms", "select_ms", "fit_ms", "merge_ms", "total_ms"}
    with pytest.raises(daa.InvalidArgument):
        pipe.run(img[:, :-1])
    with pytest.raises(daa.Error):
        pipe.run(img.astype(np.float32) if dtype != np.float32 else img.astype(np.uint8))
