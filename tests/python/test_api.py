"""The package surface: version, registry, contexts, errors, dtype/shape checks, strided and
non-contiguous inputs (each must give exactly what its contiguous copy gives)."""

import numpy as np
import pytest

import daa
from conftest import BACKENDS, random_image, required_backends


def test_version_and_registry():
    assert daa.version() == daa.__version__
    assert len(daa.version().split(".")) == 3
    names = [b["name"] for b in daa.backends()]
    assert "reference" in names
    for b in daa.backends():
        assert set(b) == {"name", "available", "reason", "devices"}
        assert b["available"] == (b["reason"] == "") or b["available"]
        for d in b["devices"]:
            assert set(d) == {"name", "vendor", "driver", "type"}


def test_required_backends_are_available():
    missing = [n for n in required_backends() if n not in BACKENDS]
    assert not missing, f"DAA_REQUIRE_BACKENDS lists {missing}, not available here"


def test_context_names(backend):
    ctx = daa.Context(backend)
    assert ctx.backend == backend
    info = next(b for b in daa.backends() if b["name"] == backend)
    assert ctx.device in [d["name"] for d in info["devices"]]
    assert ctx.device_info["name"] == ctx.device
    assert ctx.usable
    assert backend in repr(ctx)


def test_auto_context_is_an_available_backend():
    assert daa.Context("auto").backend in BACKENDS


def test_unknown_backend_is_an_error():
    with pytest.raises(daa.Error) as e:
        daa.Context("no-such-backend")
    assert "no-such-backend" in str(e.value)


def test_error_hierarchy():
    assert issubclass(daa.InvalidArgument, daa.Error) and issubclass(daa.InvalidArgument, ValueError)
    assert issubclass(daa.OutOfMemory, daa.Error) and issubclass(daa.OutOfMemory, MemoryError)
    for e in (daa.Unsupported, daa.DeviceError, daa.IoError):
        assert issubclass(e, daa.Error)
    assert issubclass(daa.Error, RuntimeError)


@pytest.mark.parametrize("dtype", [np.float64, np.int16, np.int32, np.int8, np.bool_, np.float16, np.uint32])
def test_other_dtypes_are_type_errors(ref, dtype):
    img = np.zeros((8, 9), dtype=dtype)
    with pytest.raises(TypeError) as e:
        ref.morph(img)
    msg = str(e.value)
    assert np.dtype(dtype).name in msg and "uint8" in msg and "uint16" in msg and "float32" in msg


def test_shape_errors(ref):
    for bad in (np.zeros(5, np.uint8), np.zeros((2, 3, 4), np.uint8), np.zeros((), np.uint8)):
        with pytest.raises(daa.InvalidArgument, match="2-D"):
            ref.morph(bad)
    with pytest.raises(daa.InvalidArgument):
        ref.morph(np.zeros((0, 5), np.uint8))
    with pytest.raises(TypeError, match="numpy array"):
        ref.morph([[1, 2], [3, 4]])


def test_library_messages_name_the_argument(ref):
    img = np.zeros((16, 16), np.uint8)
    with pytest.raises(daa.InvalidArgument, match=r"w = 0 .*\[1, 64\]"):
        ref.morph(img, w=0)
    with pytest.raises(daa.InvalidArgument, match="radius"):
        ref.select(img, radius=0)
    with pytest.raises(daa.InvalidArgument, match="polarity"):
        ref.select(img, polarity="grey")
    with pytest.raises(daa.Error, match="variant"):
        ref.horn_schunck(img, img, variant="lucas_kanade")
    with pytest.raises(daa.InvalidArgument):
        ref.horn_schunck(img, np.zeros((16, 15), np.uint8))
    with pytest.raises(daa.InvalidArgument):
        ref.fit(img, [(100, 100)])


def test_non_finite_float_input_is_invalid(ref):
    img = np.zeros((8, 8), np.float32)
    img[3, 4] = np.nan
    with pytest.raises(daa.InvalidArgument):
        ref.morph(img)


def test_unsupported_variant(backend):
    if backend == "reference":
        pytest.skip("gauss_seidel_lex is the reference's own")
    img = np.zeros((8, 8), np.uint8)
    with pytest.raises(daa.Unsupported):
        daa.Context(backend).horn_schunck(img, img, variant="gauss_seidel_lex")


def test_fit_positions(ref, rng):
    img = random_image(rng, np.uint8, 30, 40)
    xy = np.array([[3, 4], [20, 10], [39, 29]])
    by_array = ref.fit(img, xy)
    by_list = ref.fit(img, [(3, 4), (20, 10), (39, 29)])
    rec = np.zeros(3, dtype=[("x", "i8"), ("y", "i8"), ("other", "f4")])
    rec["x"], rec["y"] = xy[:, 0], xy[:, 1]
    by_struct = ref.fit(img, rec)
    for f in (by_list, by_struct):
        assert np.array_equal(f, by_array)
    assert list(by_array["x"]) == [3, 20, 39] and list(by_array["y"]) == [4, 10, 29]
    assert by_array["descriptor"].shape == (3, 19)
    assert len(daa.descriptor_names()) == 19
    assert len(ref.fit(img, np.zeros((0, 2), np.int32))) == 0
    with pytest.raises(TypeError, match="integer"):
        ref.fit(img, xy.astype(np.float64))
    with pytest.raises(daa.InvalidArgument, match="x and y"):
        ref.fit(img, np.zeros(2, dtype=[("a", "i4"), ("b", "i4")]))
    with pytest.raises(daa.InvalidArgument, match=r"\(n, 2\)"):
        ref.fit(img, np.zeros((3, 3), np.int32))


def layouts(a):
    """The same pixels in layouts numpy makes: views with a row stride, column strides,
    negative strides, Fortran order, read-only."""
    big = np.zeros((a.shape[0] * 2 + 3, a.shape[1] * 3 + 5), a.dtype)
    big[1:1 + a.shape[0], 2:2 + a.shape[1]] = a
    yield "row-strided window", big[1:1 + a.shape[0], 2:2 + a.shape[1]]
    wide = np.zeros((a.shape[0], a.shape[1] * 2), a.dtype)
    wide[:, ::2] = a
    yield "every other column", wide[:, ::2]
    tall = np.zeros((a.shape[0] * 2, a.shape[1]), a.dtype)
    tall[::2] = a
    yield "every other row", tall[::2]
    yield "flipped rows", np.flipud(np.flipud(a).copy())
    yield "flipped columns", np.fliplr(np.fliplr(a).copy())
    yield "fortran order", np.asfortranarray(a)
    yield "transposed view", np.ascontiguousarray(a.T).T
    ro = a.copy()
    ro.setflags(write=False)
    yield "read-only", ro


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_strided_and_non_contiguous_inputs(backend, rng, dtype):
    ctx = daa.Context(backend)
    a = random_image(rng, dtype, 37, 53)
    want_b, want_d = ctx.morph(a, w=2)
    want_u, want_v = ctx.horn_schunck(a, a[::-1].copy(), iterations=3)
    for name, view in layouts(a):
        assert np.array_equal(view, a)
        b, d = ctx.morph(view, w=2)
        assert np.array_equal(b, want_b) and np.array_equal(d, want_d), name
        u, v = ctx.horn_schunck(view, a[::-1], iterations=3)
        assert np.array_equal(u, want_u) and np.array_equal(v, want_v), name


def test_outputs_are_owned_arrays(ref, rng):
    a = random_image(rng, np.uint16, 20, 30)
    b, d = ref.morph(a)
    assert b.dtype == np.uint16 and b.shape == a.shape and b.flags.c_contiguous and b.flags.writeable
    b[:] = 0  # writable, and owned: the next call is unaffected
    b2, _ = ref.morph(a)
    assert b2.any() or not a.any()
    c = ref.select(b2, threshold=0.0)
    assert c.dtype.names == ("x", "y", "response")
