#!/usr/bin/env bash
# CLI: daa detect / eval / train / horizon on short synthetic sequences and a real clip:
# one JSON line per frame, --annotate PNGs, eval tables and ROC, bad input (missing video, a
# frame whose size changes, an unreadable model, labels that do not match) gives a clear
# error naming file and frame and keeps the lines already written.
# usage: bash test_detect.sh DAA_BINARY DATA_DIR
set -euo pipefail
daa="$1"
data="$2"
src="$(cd "$(dirname "$0")/../.." && pwd)"
. "$(dirname "$0")/lib.sh"
cd "$work"
spec="synth:frames=14,seed=5,width=320,height=240,targets=3,sbr=1.4"

# detect (cascade, default model) + the scene's truth, annotated PNGs
expect_code 0 "" -- "$daa" detect --method cascade "$spec" -o c.jsonl --write-truth t.json --annotate ann
[ "$(wc -l < c.jsonl)" -eq 14 ] || fail "cascade wrote $(wc -l < c.jsonl) lines, expected 14"
[ "$(ls ann | wc -l)" -eq 14 ] || fail "--annotate wrote $(ls ann | wc -l) PNGs"
python3 - <<'PY' || fail "detections JSON lines malformed"
import json
for i, line in enumerate(open("c.jsonl")):
    j = json.loads(line)
    assert j["frame"] == i and j["width"] == 320 and j["height"] == 240
    for d in j["detections"]:
        assert set(["x", "y", "box", "score", "polarity", "track", "stage"]) <= set(d), d
        assert d["stage"] in (1, 2, 3) and d["polarity"] in ("bright", "dark")
PY
# the planted targets reach stage 3 by the last frame
python3 - <<'PY' || fail "no stage 3 detection on a planted target in the last frame"
import json, math
t = json.load(open("t.json"))
last = [json.loads(l) for l in open("c.jsonl")][-1]
truth = [x for x in t["frames"][-1]["targets"] if x["visible"]]
hits = sum(any(d["stage"] == 3 and math.hypot(d["x"] - x["x"], d["y"] - x["y"]) <= 4 for d in last["detections"]) for x in truth)
assert truth and hits >= len(truth) - 1, (hits, len(truth))
PY

# eval: table + ROC PNG + JSON
expect_code 0 "" -- "$daa" eval c.jsonl t.json --roc roc.png --json e.json
grep -q "| TP% | Stage 1 FP/frame | Stage 2 FP/frame | Stage 3 FP/frame" out.txt || fail "eval table missing"
[ -s roc.png ] || fail "no ROC PNG"
python3 -c "import json; j=json.load(open('e.json')); assert j['frames']==14 and len(j['roc'])==3" || fail "eval JSON"

# flow detector on a moving camera
# (reference: every backend has K5)
expect_code 0 "" -- "$daa" detect --backend reference --method flow "synth:frames=4,seed=6,width=200,height=150,targets=2,sbr=1.5,dx=1" -o f.jsonl
[ "$(wc -l < f.jsonl)" -eq 4 ] || fail "flow wrote $(wc -l < f.jsonl) lines"
grep -qF "flow (K5) on" out.txt || fail "flow summary does not name K5: $(cat out.txt)"
grep -qF "ms per frame: decode" out.txt || fail "no per-stage times: $(cat out.txt)"
grep -qF " background_fit " out.txt || fail "the flow detector's stages are not reported: $(cat out.txt)"
# Halide's GPU targets run the flow detector on K5 as every backend does.
for gpu in halide-opencl halide-vulkan; do
  "$daa" info --backend "$gpu" >/dev/null 2>&1 || continue
  expect_code 0 "" -- "$daa" detect --backend "$gpu" --method flow "synth:frames=3,seed=6,width=200,height=150" -o fh.jsonl
  grep -qF "flow (K5) on $gpu" out.txt || fail "$gpu flow summary: $(cat out.txt)"
  break
done
# K4 + host pre-warp, and --motion: one line per frame pair with the fit and its error
mspec="synth:frames=4,seed=6,width=200,height=150,targets=2,sbr=1.5,dx=3,rot=0.002"
expect_code 0 "" -- "$daa" detect --method flow --flow single "$mspec" -o f1.jsonl --motion m.jsonl
grep -qF "flow (K4, host pre-warp) on" out.txt || fail "--flow single summary: $(cat out.txt)"
python3 - <<'PY' || fail "--motion lines malformed"
import json
lines = [json.loads(l) for l in open("m.jsonl")]
assert [l["frame"] for l in lines] == [1, 2, 3], lines
assert all(len(l["motion"]) == 6 and l["max_error_px"] >= 0 for l in lines), lines
PY
expect_code 2 "--flow" -- "$daa" detect --method flow --flow k6 "$mspec" -o f2.jsonl
expect_code 2 "--warps" -- "$daa" detect --method flow --flow single --warps 3 "$mspec" -o f2.jsonl
# the cascade's --motion: its camera shift, a translation, within 0.5 px of the scene's
cspec="synth:frames=4,seed=6,width=640,height=512,targets=2,dx=3,dy=-2"
expect_code 0 "" -- "$daa" detect --method cascade --model none "$cspec" -o f2.jsonl --motion m2.jsonl
python3 - <<'PY' || fail "cascade --motion lines malformed or off: $(cat m2.jsonl)"
import json
lines = [json.loads(l) for l in open("m2.jsonl")]
assert [l["frame"] for l in lines] == [1, 2, 3], lines
assert all(l["motion"][:2] == [1, 0] and l["motion"][3:5] == [0, 1] for l in lines), lines
assert all(l["max_error_px"] <= 0.5 for l in lines), lines
PY
expect_code 2 "--motion" -- "$daa" detect --method cascade --model none --no-camera-motion "$cspec" -o f2.jsonl \
  --motion m2.jsonl

# horizon
expect_code 0 "" -- "$daa" horizon "$data/drone_detection_airplane/frames/V_AIRPLANE_010/frame_0150.png" -o mask.png
grep -q '"found":true' out.txt || fail "no horizon in V_AIRPLANE_010 frame 150"
[ -s mask.png ] || fail "no mask"

# train (closed loop) on a tiny scene, then detect with that model
expect_code 0 "" -- "$daa" train -o m.json "synth:frames=8,seed=9,width=320,height=240,targets=8" --threshold 0.01
[ -s m.json ] && [ -s m.svm.yml ] || fail "train wrote no model"
expect_code 0 "" -- "$daa" detect --method cascade --model m.json "$spec" -o c2.jsonl --frames 3
[ "$(wc -l < c2.jsonl)" -eq 3 ] || fail "--frames 3 wrote $(wc -l < c2.jsonl) lines"

# bad input
expect_code 1 "no-such.mp4" -- "$daa" detect --method cascade no-such.mp4 -o x.jsonl
echo '{ broken' > bad.json
expect_code 1 "bad.json" -- "$daa" detect --method cascade --model bad.json "$spec" -o x.jsonl
expect_code 2 "--method" -- "$daa" detect --method magic "$spec" -o x.jsonl
# a frame whose size changes mid-stream: the error names the sequence and frame; the lines
# of the frames before it stay in the output
mkdir seq
cp ann/frame_00000.png seq/f_000.png
cp ann/frame_00001.png seq/f_001.png
cp "$data/drone_detection_airplane/frames/IR_AIRPLANE_004/frame_0150.png" seq/f_002.png
expect_code 2 "frame 2" -- "$daa" detect --method cascade "seq/f_*.png" -o part.jsonl
[ "$(wc -l < part.jsonl)" -eq 2 ] || fail "the lines before the bad frame were not kept: $(wc -l < part.jsonl)"
# labels that do not match the detections (a 320x240 run against a 640x512 clip's labels)
expect_code 2 "frame 0" -- "$daa" eval c.jsonl "$src/data/labels/V_AIRPLANE_010.json"
echo "test_detect: all passed"
