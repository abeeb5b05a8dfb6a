#!/usr/bin/env python3
"""The cascade on a synthetic sequence and on a real clip, scored against ground truth, with
the ROC of each stage and a Horn-Schunck flow field drawn by matplotlib.

    pip install .                                     # the daa package (scripts/bootstrap first)
    pip install -r examples/python/requirements.txt   # matplotlib, imageio-ffmpeg
    python examples/python/cascade_demo.py [--backend auto] [--out out/python-demo]
        [--clip data/drone_detection_airplane/video/IR_AIRPLANE_004.mp4] [--frames 120]

Writes into --out: synthetic_roc.png, <clip>_roc.png, flow_field.png and the evaluation
JSON of each sequence (the layout of `daa eval --json`; python -m daa.plot draws it too).
"""

import argparse
import json
import os
import time

import numpy as np

import daa
import daa.plot

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))


def grey_frames(path, limit):
    """The clip's frames as uint8 grey (BT.601 luma, as daa's own reader makes them)."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(path)
    meta = next(reader)
    w, h = meta["size"]
    for k, raw in enumerate(reader):
        if k >= limit:
            break
        rgb = np.frombuffer(raw, np.uint8).reshape(h, w, 3).astype(np.float32)
        yield np.rint(rgb @ np.array([0.299, 0.587, 0.114], np.float32)).clip(0, 255).astype(np.uint8)


def run_cascade(ctx, frames, model):
    det = daa.CascadeDetector(ctx, model=model)
    t0 = time.perf_counter()
    out = [det.process(f) for f in frames]
    return out, time.perf_counter() - t0


def synthetic(ctx, out, model, frames):
    scene = daa.synthesize(640, 480, seed=11, frames=frames, targets=6)
    dets, s = run_cascade(ctx, scene.frames, model)
    truth = os.path.join(out, "synthetic_truth.json")
    scene.write_truth(truth)
    result = daa.evaluate(dets, truth)
    print(f"synthetic 640x480, {frames} frames: {s:.2f} s ({frames / s:.1f} fps); as run: {result['as_run']}")
    return result, scene


def real_clip(ctx, out, model, clip, frames):
    name = os.path.splitext(os.path.basename(clip))[0]
    labels = os.path.join(ROOT, "data", "labels", name + ".json")
    with open(labels) as f:
        n = min(frames, json.load(f)["frames"])
    video = list(grey_frames(clip, n))
    dets, s = run_cascade(ctx, video, model)
    # score only the frames run: a copy of the labels cut to them
    with open(labels) as f:
        truth = json.load(f)
    truth["frames"] = len(video)
    truth["truth"] = [t for t in truth["truth"] if t["frame"] < len(video)]
    cut = os.path.join(out, name + "_truth.json")
    with open(cut, "w") as f:
        json.dump(truth, f)
    result = daa.evaluate(dets, cut, radius=8.0)
    print(f"{name} {video[0].shape[1]}x{video[0].shape[0]}, {len(video)} frames: {s:.2f} s; as run: {result['as_run']}")
    return name, result, video


def draw_flow(ctx, frame1, frame2, path, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    u, v = ctx.horn_schunck(frame1, frame2, alpha=0.02, iterations=200, variant="sor")
    h, w = u.shape
    step = max(1, min(h, w) // 32)
    ys, xs = np.mgrid[step // 2:h:step, step // 2:w:step]
    fig, axes = plt.subplots(1, 2, figsize=(13, 5), layout="constrained")
    axes[0].imshow(frame1, cmap="gray")
    # arrows: the 95th percentile of |w| drawn 0.8 grid steps long (y is down in the image)
    scale = max(float(np.percentile(np.hypot(u, v), 95)), 1e-6) / (0.8 * step)
    axes[0].quiver(xs, ys, u[ys, xs], v[ys, xs], color="yellow", angles="xy", scale_units="xy", scale=scale)
    axes[0].set_title(f"{title}: flow vectors (scaled)")
    mag = axes[1].imshow(np.hypot(u, v), cmap="magma")
    fig.colorbar(mag, ax=axes[1], label="|w| px/frame")
    axes[1].set_title(f"median u {np.median(u):.3f}, v {np.median(v):.3f} px/frame")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--backend", default="auto")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "python-demo"))
    ap.add_argument("--clip", default=os.path.join(ROOT, "data", "drone_detection_airplane", "video",
                                                   "IR_AIRPLANE_004.mp4"))
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--model", default=os.path.join(ROOT, "models", "default.json"))
    ap.add_argument("--real-model", default=os.path.join(ROOT, "models", "real_clips.json"))
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    ctx = daa.Context(args.backend)
    print(f"daa {daa.version()} on {ctx.backend} ({ctx.device})")

    syn, scene = synthetic(ctx, args.out, args.model, args.frames)
    name, real, video = real_clip(ctx, args.out, args.real_model, args.clip, args.frames)
    for stem, doc in (("synthetic", syn), (name, real)):
        with open(os.path.join(args.out, stem + "_eval.json"), "w") as f:
            json.dump(doc, f, indent=1)
        print(daa.plot.plot_roc([doc], os.path.join(args.out, stem + "_roc.png"), [stem]))

    moving = daa.synthesize(640, 480, seed=5, frames=2, targets=4, camera_dx=0.6, camera_dy=0.3)
    draw_flow(ctx, moving.frames[0], moving.frames[1], os.path.join(args.out, "flow_field.png"),
              "synthetic, camera (0.6, 0.3) px/frame")
    draw_flow(ctx, video[0], video[1], os.path.join(args.out, name + "_flow_field.png"), name)
    print(os.path.join(args.out, "flow_field.png"))


if __name__ == "__main__":
    main()
