#!/usr/bin/env bash
# Every OpenCL C source under kernels/ compiles without a warning (-Wall -Wextra -Werror) for
# every pixel type, checked by clang's OpenCL front end. At run time the OpenCL backend builds
# with -w (PoCL's own builtins print ABI notes on CPUs without AVX-512), so this is where the
# kernels' own warnings are caught.
#   test_opencl_sources.sh <source dir> <clang>
set -euo pipefail
src="$1"
clang="$2"
failed=0
for f in "$src"/kernels/*/*.cl; do
  for pixel in "-DPIXEL=uchar" "-DPIXEL=ushort" "-DPIXEL=float -DPIXEL_IS_FLOAT=1"; do
    # shellcheck disable=SC2086 # $pixel holds two options
    if ! out=$("$clang" -x cl -cl-std=CL1.2 -fsyntax-only -Xclang -finclude-default-header -Wall -Wextra -Werror \
      $pixel "$f" 2>&1); then
      echo "FAIL: ${f#"$src"/} with $pixel:"
      echo "$out"
      failed=1
    fi
  done
done
[ "$failed" = 0 ] && echo "opencl sources: $(ls "$src"/kernels/*/*.cl | wc -l) files x 3 pixel types, no warnings"
exit "$failed"
