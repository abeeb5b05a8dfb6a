# tests/cli/lib.sh - helpers every CLI test sources (`. "$(dirname "$0")/lib.sh"`).
# Each test runs in its own temporary folder, removed on exit.
work="$(mktemp -d)"; trap 'rm -rf "$work"' EXIT

fail() { echo "FAIL: $*"; exit 1; }

# expect_code CODE NEEDLE -- command...: the command exits CODE, its stderr contains NEEDLE
# (when not empty), and a failing command prints at least one error line. The command's
# stdout and stderr are left in out.txt and err.txt of the current folder.
expect_code() {
  local code="$1" needle="$2"; shift 3
  set +e; "$@" >out.txt 2>err.txt; local got=$?; set -e
  [ "$got" -eq "$code" ] || fail "'$*' exited $got, expected $code; stderr: $(cat err.txt)"
  if [ -n "$needle" ]; then grep -qF -- "$needle" err.txt || fail "'$*' stderr lacks '$needle': $(cat err.txt)"; fi
  if [ "$code" -ne 0 ]; then [ "$(wc -l < err.txt)" -ge 1 ] || fail "'$*' printed no error line"; fi
}

# png_info FILE -> "width height bitdepth colourtype" (fails on a file that is not a PNG)
png_info() {
  python3 -c "import struct,sys; d=open(sys.argv[1],'rb').read(33); assert d[:8]==b'\x89PNG\r\n\x1a\n', 'not a PNG'; w,h=struct.unpack('>II',d[16:24]); print(w,h,d[24],d[25])" "$1"
}
