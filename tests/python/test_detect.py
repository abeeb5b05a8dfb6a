"""The detectors over short synthetic sequences, scored with daa.evaluate, and the synthetic
scene generator and files through Python."""

import json
import os

import numpy as np
import pytest

import daa
from conftest import DATA_DIR


@pytest.fixture(scope="module")
def scene():
    return daa.synthesize(320, 240, seed=7, frames=12, targets=4, clouds=0.3, dead_pixels=2)


def test_synthesize_is_deterministic(scene):
    again = daa.synthesize(320, 240, seed=7, frames=12, targets=4, clouds=0.3, dead_pixels=2)
    assert scene.frames.shape == (12, 240, 320) and scene.frames.dtype == np.uint8
    assert np.array_equal(scene.frames, again.frames)
    assert np.array_equal(scene.truth, again.truth)
    other = daa.synthesize(320, 240, seed=8, frames=2, targets=4)
    assert not np.array_equal(other.frames[0], scene.frames[0])
    assert len(scene.truth) == 12 * 4 and set(scene.truth["frame"]) == set(range(12))
    assert len(scene.dead_pixels) == 2
    assert scene.sky_mask(0).shape == (240, 320)
    f32 = daa.synthesize(64, 48, dtype=np.float32, frames=1)
    assert f32.frames.dtype == np.float32
    with pytest.raises(daa.InvalidArgument, match="width"):
        daa.synthesize(0, 10)
    with pytest.raises(TypeError):
        daa.synthesize(16, 16, dtype=np.float64)


def run_cascade(ctx, scene, **kw):
    det = daa.CascadeDetector(ctx, **kw)
    return [det.process(f) for f in scene.frames]


def test_cascade_finds_the_planted_targets(backend, scene, tmp_path):
    ctx = daa.Context(backend)
    dets = run_cascade(ctx, scene)
    assert [d.frame for d in dets] == list(range(12))
    assert all((d.width, d.height) == (320, 240) for d in dets)
    truth = tmp_path / "truth.json"
    scene.write_truth(truth)
    r = daa.evaluate(dets, truth)
    assert r["frames"] == 12 and r["truth"] > 0
    assert len(r["roc"]) == 3 and len(r["as_run"]) == 3
    stage1 = r["as_run"][0]
    # synthesize's random targets (SBR >= 1.12) are K1/K2 detections by design
    assert stage1["tp"] >= 0.8, r["as_run"]
    d = dets[5].detections
    assert set(d.dtype.names) >= {"x", "y", "score", "stage", "kind", "track_id"}
    assert ((d["kind"] == daa.BRIGHT) | (d["kind"] == daa.DARK)).all()
    # K1/K2 are bit-exact on every backend, so stage 1 is the reference's exactly
    want = run_cascade(daa.Context("reference"), scene)
    for g, w in zip(dets, want):
        assert np.array_equal(np.sort(g.detections[["x", "y"]]), np.sort(w.detections[["x", "y"]]))
    # the JSONL daa detect writes, line for line
    path = tmp_path / "dets.jsonl"
    daa.write_detections(path, dets)
    lines = path.read_text().splitlines()
    assert len(lines) == 12 and json.loads(lines[3]) == json.loads(dets[3].to_json())


def test_cascade_horizon(scene):
    det = daa.CascadeDetector(daa.Context("reference"))
    det.process(scene.frames[0])
    h = det.horizon
    assert set(h) == {"found", "intercept", "slope", "line_fits", "skyline"}
    # the skyline is off by default: the straight line alone, on the planted one
    assert h["found"] and h["line_fits"] and h["skyline"] == []
    for x in (0, 160, 319):
        assert abs(h["intercept"] + h["slope"] * x - scene.horizon_row(x)) < 4, (x, h)


def test_cascade_camera_shift():
    """CascadeParams::camera_motion: the frame's content shift, the synthesiser's camera's."""
    moving = daa.synthesize(640, 512, seed=11, frames=3, targets=2, camera_dx=3.0, camera_dy=-2.0)
    on, off = daa.CascadeDetector(daa.Context("reference")), daa.CascadeDetector(daa.Context("reference"),
                                                                                 camera_motion=False)
    for k, f in enumerate(moving.frames):
        on.process(f)
        off.process(f)
        want = (3.0, -2.0) if k else (0.0, 0.0)
        assert np.allclose(on.camera_shift, want, atol=0.5), (k, on.camera_shift)
        assert off.camera_shift == (0.0, 0.0)


def test_cascade_with_the_shipped_model(scene, tmp_path):
    model = os.path.join(DATA_DIR, "..", "models", "default.json")
    if not os.path.exists(model):
        pytest.fail(f"no {model}")
    det = daa.CascadeDetector(daa.Context("reference"), model=model)
    dets = [det.process(f) for f in scene.frames]
    assert any((d.detections["llr"] != 0).any() for d in dets)
    with pytest.raises(daa.IoError):
        daa.CascadeDetector(daa.Context("reference"), model=tmp_path / "missing.json")


@pytest.mark.parametrize("flow", ["pyramid", "single"])
def test_flow_detector_on_a_moving_camera(backend, flow):
    s = daa.synthesize(256, 192, seed=3, frames=6, targets=3, camera_dx=1.0, camera_dy=0.5, dead_pixels=0)
    det = daa.FlowDetector(daa.Context(backend), iterations=30, flow=flow)
    # K5 runs where the backend has it; a backend without K5 falls back to K4
    assert det.flow_used in (flow, "single")
    dets = [det.process(f) for f in s.frames]
    assert len(dets[0]) == 0  # K4 needs two frames
    assert all(((d.detections["kind"] == daa.MOTION).all()) for d in dets)
    m = det.background_motion
    assert len(m) == 6
    # a similarity close to the identity, shifted the camera's way (+x, +y); Horn-Schunck
    # on smooth sky underestimates the 1 px shift, so only its direction is checked here
    assert abs(m[0] - 1) < 0.05 and abs(m[1]) < 0.05 and m[2] > 0 and m[5] > 0, m
    with pytest.raises(daa.InvalidArgument):
        daa.FlowDetector(daa.Context(backend), flow="k6")
    with pytest.raises(daa.InvalidArgument, match="halo_ratio"):
        daa.FlowDetector(daa.Context(backend), halo_ratio=0.5)


def test_flo_round_trip(tmp_path, rng):
    u = rng.standard_normal((7, 11)).astype(np.float32)
    v = rng.standard_normal((7, 11)).astype(np.float32)
    p = tmp_path / "f.flo"
    daa.write_flo(p, u, v[:, :])
    ru, rv = daa.read_flo(p)
    assert np.array_equal(ru, u) and np.array_equal(rv, v)
    raw = p.read_bytes()
    assert np.frombuffer(raw[:4], "<f4")[0] == np.float32(202021.25)
    assert tuple(np.frombuffer(raw[4:12], "<i4")) == (11, 7)
    with pytest.raises(TypeError):
        daa.write_flo(p, u.astype(np.uint8), v)
    with pytest.raises(daa.IoError):
        daa.read_flo(tmp_path / "missing.flo")


def test_rubberwhale_ground_truth_reads():
    u, v = daa.read_flo(os.path.join(DATA_DIR, "middlebury_rubberwhale", "flow10.flo"))
    assert u.shape == v.shape and u.ndim == 2 and u.dtype == np.float32


def test_image_round_trip(tmp_path, rng):
    a = rng.integers(0, 65536, (9, 13)).astype(np.uint16)
    daa.write_image(tmp_path / "a.png", a)
    assert np.array_equal(daa.read_image(tmp_path / "a.png"), a)
    info = daa.read_image_info(tmp_path / "a.png")
    assert info == {"format": "png", "width": a.shape[1], "height": a.shape[0], "channels": 1,
                    "bytes_per_sample": a.itemsize}
