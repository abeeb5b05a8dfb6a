#!/usr/bin/env bash
# CLI: info, morph, candidates, fit on small files; bad input; exit codes (0 ok, 2 usage, 1 failure).
set -euo pipefail
daa="$1"
. "$(dirname "$0")/lib.sh"
cd "$work"

# A 40x30 grey frame (value 60) with a bright dot at (25, 12) and a dark dot at (9, 20):
# 8-bit and 16-bit PGM.
python3 - <<'PY'
w, h = 40, 30
px = [[60] * w for _ in range(h)]
px[12][25] = 220
px[20][9] = 5
with open("frame8.pgm", "wb") as f:
    f.write(b"P5 %d %d 255\n" % (w, h)); f.write(bytes(v for row in px for v in row))
with open("frame16.pgm", "wb") as f:
    f.write(b"P5 %d %d 65535\n" % (w, h))
    f.write(b"".join((v * 257).to_bytes(2, "big") for row in px for v in row))
with open("truncated.png", "wb") as f:
    f.write(bytes([0x89, 0x50, 0x4E, 0x47, 0x0D, 0x0A, 0x1A, 0x0A, 0, 0, 0, 13]))
PY


# info
expect_code 0 "" -- "$daa" info
grep -q "reference: available" out.txt || fail "info does not list reference as available"
expect_code 0 "" -- "$daa" info --json
python3 - out.txt <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
assert "version" in j and isinstance(j["backends"], list), j
for b in j["backends"]:
    assert set(b) >= {"name", "available", "reason", "devices"}, b
assert any(b["name"] == "reference" and b["available"] for b in j["backends"])
PY

# morph: outputs keep the input's bit depth
expect_code 0 "" -- "$daa" morph --backend reference --w 2 frame8.pgm --bright b8.png --dark d8.png
[ "$(png_info b8.png)" = "40 30 8 0" ] || fail "b8.png is $(png_info b8.png)"
expect_code 0 "" -- "$daa" morph frame16.pgm --bright b16.png --dark d16.png
[ "$(png_info d16.png)" = "40 30 16 0" ] || fail "d16.png is $(png_info d16.png)"

# candidates: the bright dot and the dark dot, in JSON with the documented field names
expect_code 0 "" -- "$daa" candidates --polarity both --threshold 0.1 --radius 3 frame8.pgm --json
python3 - out.txt <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))["candidates"]
assert len(c) == 2, c
assert {k for k in c[0]} >= {"x", "y", "response", "polarity"}
assert (c[0]["x"], c[0]["y"], c[0]["polarity"]) == (25, 12, "bright"), c
assert (c[1]["x"], c[1]["y"], c[1]["polarity"]) == (9, 20, "dark"), c
assert abs(c[0]["response"] - 160 / 255) < 1e-12, c
PY
cp out.txt cands.json
expect_code 0 "" -- "$daa" candidates --polarity dark --max 1 frame16.pgm
grep -q "1 candidates" out.txt || fail "dark-only candidates: $(cat out.txt)"

# mask: a mask of zeros removes every candidate
python3 -c "open('zero.pgm','wb').write(b'P5 40 30 255\n' + bytes(1200))"
expect_code 0 "" -- "$daa" candidates --mask zero.pgm frame8.pgm
grep -q "^0 candidates" out.txt || fail "mask ignored: $(cat out.txt)"
python3 -c "open('small.pgm','wb').write(b'P5 4 3 255\n' + bytes(12))"
expect_code 2 "must be 8-bit 40x30" -- "$daa" candidates --mask small.pgm frame8.pgm

# fit: at a position and from the candidates file
expect_code 0 "" -- "$daa" fit --r 5 frame8.pgm --at 25,12 --at 9,20 --json
python3 - out.txt <<'PY'
import json, sys
f = json.load(open(sys.argv[1]))["fits"]
assert len(f) == 2
for fit in f:
    assert set(fit) >= {"x", "y", "descriptor", "sse", "centre"}, fit
    assert len(fit["descriptor"]) == 19
assert f[0]["centre"] == [0, 0], f[0]
PY
expect_code 0 "" -- "$daa" fit frame8.pgm --candidates cands.json --json
python3 -c "import json,sys; assert len(json.load(open('out.txt'))['fits']) == 2"

# bad usage -> 2, failures -> 1, one clear line, no partial output
expect_code 2 "unknown option --frobnicate" -- "$daa" morph --frobnicate frame8.pgm
expect_code 2 "w = 0 is outside [1, 64]" -- "$daa" morph --w 0 frame8.pgm --bright x.png --dark y.png
[ ! -e x.png ] && [ ! -e y.png ] || fail "failed morph left output behind"
expect_code 2 "--radius = 'abc' is not an integer" -- "$daa" candidates --radius abc frame8.pgm
expect_code 2 "radius = 0 is outside" -- "$daa" candidates --radius 0 frame8.pgm
expect_code 2 "--polarity" -- "$daa" candidates --polarity up frame8.pgm
expect_code 2 "r = 40 is outside [1, 32]" -- "$daa" fit --r 40 frame8.pgm --at 1,1
expect_code 2 "at[0] = (99, 1) is outside" -- "$daa" fit frame8.pgm --at 99,1
expect_code 2 "either --at" -- "$daa" fit frame8.pgm
expect_code 2 "unknown command" -- "$daa" frobnicate
expect_code 2 "" -- "$daa"
expect_code 1 "no such file" -- "$daa" morph missing.png --bright x.png --dark y.png
expect_code 1 "truncated" -- "$daa" candidates truncated.png
expect_code 1 "cannot write image" -- "$daa" morph frame8.pgm --bright nodir/x.png --dark y.png
ls -a | grep tmp >/dev/null && fail "temporary files left behind: $(ls -a)"
expect_code 1 "not valid JSON" -- "$daa" fit frame8.pgm --candidates frame8.pgm
expect_code 2 "backend = 'nope' is unknown" -- "$daa" morph --backend nope frame8.pgm --bright x.png --dark y.png

# --help on every command
for c in info morph candidates fit flow synth demo; do
  expect_code 0 "" -- "$daa" "$c" --help
  grep -q "usage: daa $c" out.txt || fail "$c --help: $(cat out.txt)"
done
expect_code 0 "" -- "$daa" --help
echo "cli basic: ok"
