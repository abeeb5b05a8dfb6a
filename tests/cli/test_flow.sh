#!/usr/bin/env bash
# CLI: daa flow on the RubberWhale pair and tiny generated frames; .flo header and size, the
# --vis PNG, exit codes (0 ok, 2 bad usage, 1 failure) and no output left by a failed run.
# usage: bash test_flow.sh DAA_BINARY DATA_DIR
set -euo pipefail
daa="$1"
data="$2"
. "$(dirname "$0")/lib.sh"
cd "$work"
# flo_header FILE -> "magic width height bytes"
flo_header() { python3 -c "import struct,sys,os; d=open(sys.argv[1],'rb').read(12); m,w,h=struct.unpack('<fii',d); print(m,w,h,os.path.getsize(sys.argv[1]))" "$1"; }
# no_outputs: nothing but the inputs and the captured streams in the work folder
no_outputs() {
  local extra
  extra="$(ls -A | grep -vxE 'a8\.pgm|b8\.pgm|a16\.pgm|small8\.pgm|truncated\.png|out\.txt|err\.txt|rw\.flo|rw\.png|shift\.flo' || true)"
  [ -z "$extra" ] || fail "a failed run left files behind: $extra"
}

# Tiny frames: a smooth 8-bit pattern and the same pattern shifted right by 1 px (41x29);
# a 16-bit copy, a frame of another size, and a truncated PNG.
python3 - <<'PY'
import math
w, h = 41, 29
def pat(x, y):
    return 0.5 + 0.2 * math.sin(2 * math.pi * (x / 13 + y / 23)) + 0.2 * math.cos(2 * math.pi * (x / 17 - y / 11))
def pgm(name, w, h, f, maxval=255):
    with open(name, "wb") as o:
        o.write(b"P5 %d %d %d\n" % (w, h, maxval))
        for y in range(h):
            for x in range(w):
                v = round(f(x, y) * maxval)
                o.write(v.to_bytes(2, "big") if maxval > 255 else bytes([v]))
pgm("a8.pgm", w, h, pat)
pgm("b8.pgm", w, h, lambda x, y: pat(x - 1, y))
pgm("a16.pgm", w, h, pat, 65535)
pgm("small8.pgm", w - 1, h, pat)
with open("truncated.png", "wb") as f:
    f.write(bytes([0x89, 0x50, 0x4E, 0x47, 0x0D, 0x0A, 0x1A, 0x0A, 0, 0, 0, 13]))
PY

# --help states the defaults and ranges
expect_code 0 "" -- "$daa" flow --help
for s in "default 0.02" "default 100" "default gauss_seidel" "(0, 2)" "[0, 100000]" "-o OUT.flo"; do
  grep -qF -- "$s" out.txt || fail "flow --help lacks '$s'"
done

# RubberWhale at the defaults: header, size, picture, and the end-point error (< 0.40 px;
# the reference measures 0.366 px at alpha 0.02, 100 Gauss-Seidel sweeps)
rw="$data/middlebury_rubberwhale"
[ -f "$rw/frame10.png" ] || fail "no RubberWhale pair under $rw"
expect_code 0 "" -- "$daa" flow --backend reference "$rw/frame10.png" "$rw/frame11.png" -o rw.flo --vis rw.png
[ "$(flo_header rw.flo)" = "202021.25 584 388 $((12 + 8 * 584 * 388))" ] || fail "rw.flo header/size: $(flo_header rw.flo)"
[ "$(png_info rw.png)" = "584 388 8 2" ] || fail "rw.png is not a 584x388 8-bit RGB PNG: $(png_info rw.png)"
python3 - rw.flo "$rw/flow10.flo" <<'PY'
import math, struct, sys
def flo(p):
    d = open(p, "rb").read()
    m, w, h = struct.unpack("<fii", d[:12])
    return w, h, struct.unpack("<%df" % (2 * w * h), d[12:])
w, h, f = flo(sys.argv[1])
_, _, g = flo(sys.argv[2])
s = n = 0
for i in range(w * h):
    gu, gv = g[2 * i], g[2 * i + 1]
    if abs(gu) > 1e9 or abs(gv) > 1e9:
        continue
    s += math.hypot(f[2 * i] - gu, f[2 * i + 1] - gv); n += 1
epe = s / n
print("RubberWhale EPE via daa flow: %.4f px" % epe)
assert epe < 0.40, epe
PY

# Tiny pair, every variant, 8-bit: the pattern moved 1 px right, so the mean u is near 1 and
# the mean v near 0; "-oFILE" works as well as "-o FILE".
for variant in jacobi gauss_seidel sor; do
  expect_code 0 "" -- "$daa" flow --variant "$variant" --alpha 0.01 --iterations 300 a8.pgm b8.pgm -o shift.flo
  [ "$(flo_header shift.flo)" = "202021.25 41 29 $((12 + 8 * 41 * 29))" ] || fail "shift.flo: $(flo_header shift.flo)"
  python3 - shift.flo <<'PY'
import struct, sys
d = open(sys.argv[1], "rb").read()
m, w, h = struct.unpack("<fii", d[:12])
f = struct.unpack("<%df" % (2 * w * h), d[12:])
# interior only (5 px from the replicate border)
us = [f[2 * (y * w + x)] for y in range(5, h - 5) for x in range(5, w - 5)]
vs = [f[2 * (y * w + x) + 1] for y in range(5, h - 5) for x in range(5, w - 5)]
mu, mv = sum(us) / len(us), sum(vs) / len(vs)
assert 0.8 < mu < 1.2 and abs(mv) < 0.2, (mu, mv)
PY
done
expect_code 0 "" -- "$daa" flow --variant sor --omega 1.5 --iterations 0 a8.pgm b8.pgm -oshift.flo
[ "$(flo_header shift.flo)" = "202021.25 41 29 $((12 + 8 * 41 * 29))" ] || fail "-oFILE: $(flo_header shift.flo)"
rm -f shift.flo

# Bad usage: exit 2, and no output file
expect_code 2 "alpha" -- "$daa" flow --alpha 0 a8.pgm b8.pgm -o bad.flo
expect_code 2 "alpha" -- "$daa" flow --alpha -1 a8.pgm b8.pgm -o bad.flo
expect_code 2 "alpha" -- "$daa" flow --alpha nan a8.pgm b8.pgm -o bad.flo
expect_code 2 "-o" -- "$daa" flow a8.pgm b8.pgm
expect_code 2 "-o" -- "$daa" flow a8.pgm b8.pgm -o
expect_code 2 "iterations" -- "$daa" flow --iterations -1 a8.pgm b8.pgm -o bad.flo
expect_code 2 "iterations" -- "$daa" flow --iterations 2.5 a8.pgm b8.pgm -o bad.flo
expect_code 2 "omega" -- "$daa" flow --variant sor --omega 2 a8.pgm b8.pgm -o bad.flo
expect_code 2 "omega" -- "$daa" flow --variant sor --omega 0 a8.pgm b8.pgm -o bad.flo
expect_code 2 "omega" -- "$daa" flow --omega 1.5 a8.pgm b8.pgm -o bad.flo
expect_code 2 "variant" -- "$daa" flow --variant gauss_seidel_lex a8.pgm b8.pgm -o bad.flo
expect_code 2 "variant" -- "$daa" flow --variant fast a8.pgm b8.pgm -o bad.flo
expect_code 2 "two input frames" -- "$daa" flow a8.pgm -o bad.flo
expect_code 2 "unknown option" -- "$daa" flow --beta 1 a8.pgm b8.pgm -o bad.flo
expect_code 2 "frames differ" -- "$daa" flow a8.pgm small8.pgm -o bad.flo
expect_code 2 "frames differ" -- "$daa" flow a8.pgm a16.pgm -o bad.flo --vis bad.png
no_outputs

# Failures: exit 1, and no output file (the picture is not left behind either)
expect_code 1 "missing.png" -- "$daa" flow a8.pgm missing.png -o bad.flo --vis bad.png
expect_code 1 "truncated.png" -- "$daa" flow truncated.png b8.pgm -o bad.flo
expect_code 1 "no/such/dir/bad.flo" -- "$daa" flow a8.pgm b8.pgm -o no/such/dir/bad.flo
expect_code 1 "" -- "$daa" flow a8.pgm b8.pgm -o no/such/dir/bad.flo --vis bad.png
expect_code 1 "" -- "$daa" flow a8.pgm b8.pgm -o bad.flo --vis no/such/dir/bad.png
no_outputs

# K5 (--multiscale): --help states its defaults; RubberWhale at the K5 defaults with a
# picture (EPE < 0.28 px; the float64 reference measures 0.25 px); a 6 px shift that K4
# cannot follow; usage errors exit 2.
expect_code 0 "" -- "$daa" flow --help
for s in "--multiscale" "defaults to 0.0275" "--levels L" "--warps W" "[1, 100]" "--presmooth S"; do
  grep -qF -- "$s" out.txt || fail "flow --help lacks '$s'"
done
expect_code 0 "" -- "$daa" flow --multiscale --backend reference "$rw/frame10.png" "$rw/frame11.png" -o rw.flo --vis rw.png
[ "$(png_info rw.png)" = "584 388 8 2" ] || fail "multiscale rw.png: $(png_info rw.png)"
python3 - rw.flo "$rw/flow10.flo" <<'PY'
import math, struct, sys
def flo(p):
    d = open(p, "rb").read()
    m, w, h = struct.unpack("<fii", d[:12])
    return w, h, struct.unpack("<%df" % (2 * w * h), d[12:])
w, h, f = flo(sys.argv[1])
_, _, g = flo(sys.argv[2])
s = n = 0
for i in range(w * h):
    gu, gv = g[2 * i], g[2 * i + 1]
    if abs(gu) > 1e9 or abs(gv) > 1e9:
        continue
    s += math.hypot(f[2 * i] - gu, f[2 * i + 1] - gv); n += 1
epe = s / n
print("RubberWhale EPE via daa flow --multiscale: %.4f px" % epe)
assert epe < 0.28, epe
PY
python3 - <<'PY'
import math
w, h = 96, 80
def pat(x, y):
    return 0.5 + 0.2 * math.sin(2 * math.pi * (x / 29 + y / 37)) + 0.2 * math.cos(2 * math.pi * (x / 31 - y / 23))
for name, dx in (("big_a.pgm", 0), ("big_b.pgm", 6)):
    with open(name, "wb") as o:
        o.write(b"P5 %d %d 255\n" % (w, h))
        o.write(bytes(round(pat(x - dx, y) * 255) for y in range(h) for x in range(w)))
PY
mean_u() {
  python3 - "$1" <<'PY'
import struct, sys
d = open(sys.argv[1], "rb").read()
m, w, h = struct.unpack("<fii", d[:12])
f = struct.unpack("<%df" % (2 * w * h), d[12:])
us = [f[2 * (y * w + x)] for y in range(10, h - 10) for x in range(10, w - 10)]
vs = [f[2 * (y * w + x) + 1] for y in range(10, h - 10) for x in range(10, w - 10)]
print("%.3f %.3f" % (sum(us) / len(us), sum(vs) / len(vs)))
PY
}
expect_code 0 "" -- "$daa" flow --multiscale --backend reference --levels 0 --warps 5 big_a.pgm big_b.pgm -o shift.flo --vis shift.png
read -r mu mv <<<"$(mean_u shift.flo)"
python3 -c "import sys; mu, mv = $mu, $mv; assert 5.7 < mu < 6.3 and abs(mv) < 0.3, (mu, mv)" || fail "multiscale 6 px shift: mean flow $mu $mv"
expect_code 0 "" -- "$daa" flow --backend reference big_a.pgm big_b.pgm -o shift.flo
read -r mu mv <<<"$(mean_u shift.flo)"
python3 -c "assert not (5.7 < $mu < 6.3), $mu" || fail "K4 followed a 6 px shift ($mu): the multiscale check proves nothing"
rm -f shift.flo shift.png big_a.pgm big_b.pgm
expect_code 2 "only used with --multiscale" -- "$daa" flow --levels 3 a8.pgm b8.pgm -o bad.flo
expect_code 2 "only used with --multiscale" -- "$daa" flow --warps 3 a8.pgm b8.pgm -o bad.flo
expect_code 2 "warps" -- "$daa" flow --multiscale --warps 0 a8.pgm b8.pgm -o bad.flo
expect_code 2 "levels" -- "$daa" flow --multiscale --levels 33 a8.pgm b8.pgm -o bad.flo
expect_code 2 "presmooth" -- "$daa" flow --multiscale --presmooth -1 a8.pgm b8.pgm -o bad.flo
expect_code 2 "alpha" -- "$daa" flow --multiscale --alpha 0 a8.pgm b8.pgm -o bad.flo
no_outputs

echo "test_flow.sh: all checks passed"
