#!/usr/bin/env bash
# Inputs the fuzzers of fuzz/ found mishandled (docs/RELIABILITY.md), each now a clear error
# naming the argument and its allowed range, exit status 2 (bad usage) or 1 (bad file).
set -euo pipefail
daa="$1"
. "$(dirname "$0")/lib.sh"
cd "$work"

# fuzz_synth_spec: "seed=-" escaped std::stoull's std::invalid_argument ("daa detect: stoull");
# "seed=-1" was taken as 18446744073709551615.
for s in - -1 7x ""; do
  expect_code 2 "seed = '$s' is not an unsigned 64-bit integer" -- \
    "$daa" detect --method cascade --model none -o d.jsonl "synth:frames=2,width=32,height=24,seed=$s"
done
expect_code 0 "" -- "$daa" detect --method cascade --model none --quiet -o d.jsonl \
  "synth:frames=2,width=32,height=24,seed=18446744073709551615"

# fuzz_cli_args: `daa train ... -o` a name that is not UTF-8 escaped nlohmann's type_error
# from CascadeModel::save ("daa train: [json.exception.type_error.316] ...") and left an
# empty model .tmp file.
bad_name="$(printf 'm\377.json')"
expect_code 2 "is not valid UTF-8" -- "$daa" train synth:frames=4,width=48,height=32 -o "$bad_name"
[ -z "$(ls -A | grep -v -e '^out.txt$' -e '^err.txt$' -e '^d.jsonl$')" ] || fail "daa train left files behind: $(ls -A)"

# fuzz_cli_args: a folder as the detect INPUT went to OpenCV's VideoCapture, which probed
# GStreamer and the camera drivers (libusb leaked under LeakSanitizer); now a clear error.
mkdir folder
expect_code 1 "cannot open video 'folder': not a file" -- "$daa" detect --method cascade --model none -o d.jsonl folder

# fuzz_cli_args: a file OpenCV cannot read went to VideoCapture with CAP_ANY, which also asked
# the camera drivers (gphoto2 kept the USB device lists it made: LeakSanitizer, 2,505 of
# 12,494 runs); only the file readers (FFmpeg, MJPEG, GStreamer) are asked now. Under
# scripts/test-sanitizers a leak here fails the run.
printf 'not a video at all' > junk.avi
expect_code 1 "cannot open video 'junk.avi' (OpenCV VideoCapture)" -- "$daa" detect --method cascade --model none -o d.jsonl junk.avi

# fuzz_cli_args: a sequence pattern with %s went to snprintf with an int (SEGV); a pattern
# must hold exactly one %d / %0Nd, else it matches no file.
expect_code 1 "image sequence 'a%s.png' matches no file" -- "$daa" detect --method cascade --model none -o d.jsonl 'a%s.png'
# fuzz_image_decode: bytes with "DICM" at offset 128 went to OpenCV's DICOM decoder, whose gdcm
# asserted (abort) on them; read_image now takes only what its first bytes name as PNG, TIFF,
# PGM/PPM or JPEG (fuzz/corpus/image_decode/dicom_signature_gdcm_assert.bin is the input).
python3 -c "import sys; sys.stdout.buffer.write(b'\x8d' * 128 + b'DICM?')" > dicm.png
expect_code 1 "not a PNG, TIFF, PGM/PPM or JPEG file" -- "$daa" horizon dicm.png -o mask.png
# fuzz_image_decode: a 286-byte TIFF announcing 12038 x 58884 float pixels made OpenCV
# allocate 2.8 GB (libFuzzer: out-of-memory); read_image now checks the header's size first.
expect_code 1 "its header announces 12038x58884 pixels; read_image takes 1 to 65536 per side and at most 268435456 pixels" -- \
  "$daa" horizon "$(dirname "$0")/../../fuzz/corpus/image_decode/tiff_float_12038x58884_oom.tif" -o mask.png
# fuzz_detections_jsonl and fuzz_truth_json (300 s local runs, session 16): a float such as
# 5.5e21 in an integer field went through nlohmann's get<int>(), undefined behaviour
# (UBSan); now an error naming the field (host/src/detect/json_int.h). The same for a model's
# counts and --dead-pixels.
printf '{"frame": 0, "width": 64, "height": 5.5e21, "detections": []}\n' > big.jsonl
printf '{"frame": 0, "width": 64, "height": 48, "detections": []}\n' > ok.jsonl
printf '{"config":{"frames":2,"width":64,"height":48},"frames":[{"index":5.5e25,"targets":[]}]}' > big.json
printf '{"config":{"frames":2,"width":64,"height":48},"frames":[{"index":0,"targets":[]}]}' > ok.json
expect_code 1 "detections 'big.jsonl' line 1: [json.exception.out_of_range.406] height = 5.5e+21 is not an int" -- \
  "$daa" eval big.jsonl ok.json
expect_code 1 "[json.exception.out_of_range.406] index = 5.5e+25 is not an int" -- "$daa" eval ok.jsonl big.json
expect_code 0 "" -- "$daa" eval ok.jsonl ok.json
# dead_pixels JSON CODE MESSAGE: daa detect --dead-pixels on that list exits CODE saying MESSAGE.
dead_pixels() {
  echo "$1" > dead.json
  expect_code "$2" "$3" -- \
    "$daa" detect --method cascade --model none --dead-pixels dead.json -o d.jsonl synth:frames=2,width=32,height=24
}
dead_pixels '[[1, 2], [3.5, 4]]' 1 \
  "dead pixels 'dead.json' is not a JSON list of [x, y]: [json.exception.out_of_range.406] x = 3.5 is not an int"
dead_pixels '[[1, 2], [3, 1e30]]' 1 "y = 1e+30 is not an int"
dead_pixels '[[1, 2], [3]]' 1 "dead pixels 'dead.json' entry [3] is not [x, y]"
dead_pixels '[[1, 2], [3, 4]]' 0 ""
echo "PASS"
