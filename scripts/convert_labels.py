#!/usr/bin/env python3
"""Converts the Drone-detection-dataset AIRPLANE clips' MATLAB groundTruth labels to JSON.

The *_LABELS.mat files hold a Computer Vision Toolbox groundTruth MCOS object that
scipy.io.loadmat cannot decode; mcos-decoder (pinned in scripts/bootstrap) walks its
__function_workspace__ and returns one [x y w h] box (MATLAB 1-based pixel coordinates) or
None per frame. The JSON written here is what `daa eval` reads:

  {"source": ..., "clip": ..., "width": W, "height": H, "frames": N,
   "coordinates": "0-based pixel centres",
   "truth": [{"frame": k, "id": 0, "x": cx, "y": cy, "box": [x0, y0, w, h]}, ...]}

with frame k 0-based (the k-th decoded frame) and the box converted to 0-based pixel
coordinates (x0 = x_matlab - 1). The frame count and size come from the video (OpenCV is
not needed: they are passed on the command line or read from ffprobe-free defaults below).

usage: .venv/bin/python scripts/convert_labels.py DATA_DIR OUT_DIR
"""
import json
import os
import sys

from mcos_decoder import load_groundtruth

# Frame counts and sizes of the clips (from data/drone_detection_airplane/README.md).
CLIPS = {
    "IR_AIRPLANE_004": (320, 256, 327), "IR_AIRPLANE_008": (320, 256, 302),
    "IR_AIRPLANE_024": (320, 256, 309), "IR_AIRPLANE_034": (320, 256, 321),
    "IR_AIRPLANE_036": (320, 256, 313), "V_AIRPLANE_001": (640, 512, 327),
    "V_AIRPLANE_004": (640, 512, 319), "V_AIRPLANE_010": (640, 512, 323),
    "V_AIRPLANE_017": (640, 512, 312), "V_AIRPLANE_020": (640, 512, 309),
    "V_AIRPLANE_033": (640, 512, 323),
}


def convert(mat_path, clip, width, height, frames):
    boxes = load_groundtruth(mat_path)
    if len(boxes) != frames:
        raise SystemExit(f"{mat_path}: {len(boxes)} label frames, the video has {frames}")
    truth = []
    for k, b in enumerate(boxes):
        if b is None:
            continue
        x, y, w, h = (float(v) for v in b)
        x0, y0 = x - 1.0, y - 1.0  # MATLAB boxes start at pixel 1
        truth.append({"frame": k, "id": 0, "x": x0 + (w - 1.0) / 2.0, "y": y0 + (h - 1.0) / 2.0,
                      "box": [x0, y0, w, h]})
    return {"source": "Drone-detection-dataset " + os.path.basename(mat_path) + " (CC0 1.0)",
            "clip": clip, "width": width, "height": height, "frames": frames,
            "coordinates": "0-based pixel centres; box = [x0, y0, w, h]",
            "converter": "scripts/convert_labels.py with mcos-decoder 0.1.0",
            "truth": truth}


def main():
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    src = os.path.join(sys.argv[1], "drone_detection_airplane", "video")
    out = sys.argv[2]
    os.makedirs(out, exist_ok=True)
    for clip, (w, h, n) in sorted(CLIPS.items()):
        j = convert(os.path.join(src, clip + "_LABELS.mat"), clip, w, h, n)
        with open(os.path.join(out, clip + ".json"), "w") as f:
            json.dump(j, f, indent=0)
            f.write("\n")
        print(f"{clip}: {len(j['truth'])} of {n} frames labelled")


if __name__ == "__main__":
    main()
