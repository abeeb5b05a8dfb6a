#!/usr/bin/env bash
# CLI: daa synth (files, truth.json fields, determinism, bad options, nothing partial left
# behind) and daa demo on a small frame (PNG written, candidates reported).
set -euo pipefail
daa="$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"  # absolute: the test runs in a temporary folder
. "$(dirname "$0")/lib.sh"
cd "$work"

# --help on both commands
expect_code 0 "" -- "$daa" synth --help
grep -q -- "--camera-dx" out.txt || fail "synth --help does not document --camera-dx"
expect_code 0 "" -- "$daa" demo --help
grep -q -- "--threshold" out.txt || fail "demo --help does not document --threshold"

# synth: 3 frames of u8 97x61 with a moving camera, masks on
expect_code 0 "" -- "$daa" synth --width 97 --height 61 --frames 3 --targets 2 --seed 42 --camera-dx 1.5 \
  --camera-rotation 0.01 --dead-pixels 3 --masks -o seq
for k in 0000 0001 0002; do
  [ "$(png_info seq/frame_$k.png)" = "97 61 8 0" ] || fail "seq/frame_$k.png is $(png_info seq/frame_$k.png)"
  [ -f seq/mask_$k.png ] || fail "seq/mask_$k.png missing"
done
[ ! -e seq/frame_0003.png ] || fail "a fourth frame was written"
python3 - seq/truth.json <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
c = j["config"]
assert (c["width"], c["height"], c["frames"], c["type"], c["seed"]) == (97, 61, 3, "u8", 42), c
assert c["camera_dx"] == 1.5 and c["camera_rotation"] == 0.01, c
assert len(j["targets"]) == 2, j["targets"]
for t in j["targets"]:
    assert set(t) >= {"id", "shape", "polarity", "x", "y", "vx", "vy", "sigma", "sbr"}, t
    assert t["shape"] in ("blob", "wing") and t["polarity"] in ("bright", "dark"), t
    lo, hi = c["random_sbr_range"]
    assert lo <= t["sbr"] <= hi, t
assert [f["file"] for f in j["frames"]] == ["frame_0000.png", "frame_0001.png", "frame_0002.png"], j["frames"]
for k, f in enumerate(j["frames"]):
    assert f["index"] == k and len(f["targets"]) == 2, f
    for t, p in zip(f["targets"], j["targets"]):
        assert set(t) >= {"id", "x", "y", "sbr", "visible", "in_frame", "above_horizon"}, t
        assert abs(t["x"] - (p["x"] + k * p["vx"])) < 1e-9 and abs(t["y"] - (p["y"] + k * p["vy"])) < 1e-9, (t, p)
assert len(j["dead_pixels"]) == 3 and all(d["stuck"] in ("high", "low") for d in j["dead_pixels"]), j["dead_pixels"]
flow = j["background_flow"]
assert (flow["dx"], flow["dy"], flow["r"]) == (1.5, 0.0, 0.01) and (flow["cx"], flow["cy"]) == (48.0, 30.0), flow
PY

# same seed, same bytes; other seed, other bytes; u16 and f32 (TIFF)
expect_code 0 "" -- "$daa" synth --width 97 --height 61 --frames 3 --targets 2 --seed 42 --camera-dx 1.5 \
  --camera-rotation 0.01 --dead-pixels 3 -o again
cmp -s seq/frame_0002.png again/frame_0002.png || fail "same seed gave different frames"
expect_code 0 "" -- "$daa" synth --width 97 --height 61 --seed 43 -o other
cmp -s seq/frame_0000.png other/frame_0000.png && fail "different seeds gave the same frame"
expect_code 0 "" -- "$daa" synth --width 33 --height 1 --type u16 -o u16 --dead-pixels 1
[ "$(png_info u16/frame_0000.png)" = "33 1 16 0" ] || fail "u16 frame is $(png_info u16/frame_0000.png)"
expect_code 0 "" -- "$daa" synth --width 20 --height 10 --type f32 --dead-pixels 0 -o f32
[ -s f32/frame_0000.tif ] || fail "f32 frame is not a TIFF"
"$daa" morph f32/frame_0000.tif --bright b.tif --dark d.tif || fail "the f32 frame does not read back"

# bad values: exit 2, the option, its value and the range named; nothing left behind
expect_code 2 "--width = 0 is outside [1, 65536]" -- "$daa" synth --width 0 -o bad1
expect_code 2 "--noise = -1 is outside [0, 0.5]" -- "$daa" synth --noise -1 -o bad2
expect_code 2 "--camera-dx = 5000 is outside" -- "$daa" synth --camera-dx 5000 -o bad3
expect_code 2 "--frames = 0 is outside" -- "$daa" synth --frames 0 -o bad4
expect_code 2 "--width x --height" -- "$daa" synth --width 40000 --height 25000 -o bad5
expect_code 2 "--type = 'u32'" -- "$daa" synth --type u32 -o bad6
expect_code 2 "--seed = '-1'" -- "$daa" synth --seed -1 -o bad7
expect_code 2 "unknown option --nope" -- "$daa" synth --nope 1 -o bad8
expect_code 2 "-o OUTDIR is required" -- "$daa" synth --width 10
expect_code 2 "unknown option" -- "$daa" demo --nope
for d in bad1 bad2 bad3 bad4 bad5 bad6 bad7 bad8; do [ ! -e "$d" ] || fail "$d was left behind"; done
# an existing output folder is not overwritten without --force; a failed write leaves nothing
expect_code 1 "already exists" -- "$daa" synth --width 10 --height 10 -o seq
[ -f seq/frame_0002.png ] || fail "seq was damaged"
expect_code 0 "" -- "$daa" synth --width 10 --height 10 --dead-pixels 0 --force -o seq
[ ! -e seq/frame_0002.png ] || fail "--force kept old frames"
echo x > afile
expect_code 1 "cannot create" -- "$daa" synth --width 10 --height 10 -o afile/x
[ "$(cat afile)" = x ] || fail "afile was changed"
mkdir ro && chmod 555 ro
if [ "$(id -u)" != 0 ]; then
  expect_code 1 "" -- "$daa" synth --width 10 --height 10 -o ro/x
  [ -z "$(ls -A ro)" ] || fail "a failed synth left $(ls -A ro)"
fi
[ -z "$(ls -d ./*.tmp* 2>/dev/null)" ] || fail "temporary folders left behind: $(ls -d ./*.tmp*)"

# demo on a small frame: the annotated PNG and the candidates report
expect_code 0 "" -- "$daa" demo --backend reference --width 640 --height 480 --out demo.png
[ "$(png_info demo.png)" = "640 480 8 2" ] || fail "demo.png is $(png_info demo.png), expected 640x480 RGB"
grep -qE "^candidates [0-9]+ \(bright [0-9]+, dark [0-9]+\)" out.txt || fail "demo output lacks the candidates line: $(cat out.txt)"
grep -qE "^found [0-9]+ of [0-9]+ visible planted targets" out.txt || fail "demo output lacks the targets line"
grep -q "backend    reference" out.txt || fail "demo output lacks the backend"
grep -qE "morph [0-9.]+ +select [0-9.]+ +fit [0-9.]+" out.txt || fail "demo output lacks stage times"
# every planted target of the default small scene is found
found="$(sed -nE 's/^found ([0-9]+) of ([0-9]+).*/\1 \2/p' out.txt)"
[ "${found% *}" = "${found#* }" ] || fail "demo found only $found planted targets: $(cat out.txt)"
expect_code 2 "--width = 0" -- "$daa" demo --width 0
[ -z "$(ls -A . | grep '\.tmp')" ] || fail "temporary files left behind"
echo "ok"
