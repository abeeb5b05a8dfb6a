#!/usr/bin/env bash
# CLI: the Vulkan loader is opened at run time (backends/vulkan/vk_loader.cpp), so neither the
# tool nor libdaa needs libvulkan.so.1; where the loader cannot be opened (the backend's
# loader option names a missing file) `daa info --backend` says why, the vulkan backend fails
# with that reason and the reference backend still runs.
set -euo pipefail
daa="$(realpath "$1")"
. "$(dirname "$0")/lib.sh"
cd "$work"

if command -v readelf >/dev/null; then
  lib="$(ldd "$daa" | awk '/libdaa/ {print $3}')"
  for f in "$daa" ${lib:+"$lib"}; do
    if readelf -d "$f" | grep 'NEEDED.*libvulkan' >/dev/null; then fail "$f links libvulkan"; fi
  done
fi

"$daa" info > info.txt
grep -q '^  vulkan:' info.txt || { echo "vulkan backend not built: nothing to check"; exit 0; }

grep -q 'option loader:' info.txt || fail "info does not list vulkan's loader option: $(cat info.txt)"
missing="vulkan,loader=/nonexistent/libvulkan.so.1"
set +e; "$daa" info --backend "$missing" > info.txt; code=$?; set -e
[ "$code" -eq 1 ] || fail "info --backend $missing exited $code"
grep -qF 'cannot open (' info.txt && grep -qF 'no Vulkan loader: /nonexistent/libvulkan.so.1 not found' info.txt ||
  fail "info does not say the loader is missing: $(cat info.txt)"
"$daa" info --backend reference > info.txt || fail "reference does not open: $(cat info.txt)"

python3 - <<'PY'
w, h = 23, 17
with open("f.pgm", "wb") as f:
    f.write(b"P5 %d %d 255\n" % (w, h)); f.write(bytes((x * 7 + y * 13) % 256 for y in range(h) for x in range(w)))
PY
"$daa" morph --backend reference f.pgm --bright b.png --dark d.png || fail "reference morph failed"
[ -s b.png ] || fail "no bright map written"
set +e; "$daa" morph --backend "$missing" f.pgm --bright b2.png --dark d2.png 2> err.txt; code=$?; set -e
[ "$code" -ne 0 ] || fail "vulkan ran without a loader"
grep -qF 'no Vulkan loader' err.txt || fail "vulkan's error lacks the reason: $(cat err.txt)"
echo ok
