#!/usr/bin/env bash
# Installs the build into a fresh prefix, checks that the libraries export only their public
# API, then builds the consumers with find_package(daa)
# and with pkg-config, runs both, and runs the installed daa tool.
set -euo pipefail
build="$1"; work="$2"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
rm -rf "$work"; mkdir -p "$work"
prefix="$work/prefix"
cmake --install "$build" --prefix "$prefix" >/dev/null
for f in include/daa/daa.h include/daa/context.h bin/daa lib/cmake/daa/daaConfig.cmake lib/pkgconfig/daa.pc \
         lib/pkgconfig/daa-synth.pc lib/pkgconfig/daa-io.pc lib/pkgconfig/daa-detect.pc; do
  [ -e "$prefix/$f" ] || { echo "missing after install: $f"; exit 1; }
done
ls "$prefix"/lib/libdaa.so* "$prefix"/lib/libdaa_synth.so* "$prefix"/lib/libdaa_io.so* "$prefix"/lib/libdaa_detect.so* >/dev/null
if [ -e "$prefix/include/daa/../backend.h" ] || ls "$prefix/include" | grep -qv '^daa$'; then
  echo "install leaked internal headers: $(ls "$prefix/include")"; exit 1
fi
# Hidden visibility: the library exports its public API (DAA_API) and nothing internal.
leaked="$(nm -D --defined-only -C "$prefix"/lib/libdaa*.so | grep -E ' (daa::(detail|reference|opencl|vulkan|halide)::|halide_|Halide::)' | head -n 5 || true)"
[ -z "$leaked" ] || { echo "the installed library exports internal symbols, e.g.:"; echo "$leaked"; exit 1; }
nm -D --defined-only -C "$prefix"/lib/libdaa.so >"$work/libdaa.symbols"
grep -q ' daa::Context::open(' "$work/libdaa.symbols" || { echo "libdaa does not export daa::Context::open"; exit 1; }
# Into a file, not a pipe: grep -q stops reading at its match, and a longer `daa info` then
# dies of SIGPIPE on its next write, which pipefail reports as a failure with no message.
"$prefix/bin/daa" info >"$work/info.txt" || { echo "installed daa info failed"; exit 1; }
grep -q reference "$work/info.txt" || { echo "installed daa info lists no reference backend"; exit 1; }
for m in default visible ir; do  # one stage 2 model per sensor (docs/DETECTORS.md)
  [ -f "$prefix/share/daa/models/$m.json" ] && [ -f "$prefix/share/daa/models/$m.svm.yml" ] ||
    { echo "missing after install: share/daa/models/$m.json and its SVM"; exit 1; }
done

# The installed tool's defaults (the shipped model) from a folder outside the source and
# build trees, with no DAA_MODEL: the model is found beside the installed executable.
outside="$(mktemp -d)"; trap 'rm -rf "$outside"' EXIT
(cd "$outside" && env -u DAA_MODEL "$prefix/bin/daa" detect --method cascade --quiet \
   "synth:frames=6,seed=3,width=160,height=120,targets=2" -o det.jsonl >detect.txt 2>&1) ||
  { echo "installed daa detect --method cascade failed from $outside:"; cat "$outside/detect.txt"; exit 1; }
[ "$(wc -l < "$outside/det.jsonl")" -eq 6 ] || { echo "installed daa detect wrote $(wc -l < "$outside/det.jsonl") lines, expected 6"; exit 1; }
# The copy in the prefix, not the source tree's models/, was used: without it the defaults fail.
mv "$prefix/share/daa/models" "$prefix/share/daa/models.off"
if (cd "$outside" && env -u DAA_MODEL "$prefix/bin/daa" detect --method cascade --quiet \
      "synth:frames=2,width=160,height=120" -o none.jsonl >none.txt 2>&1); then
  echo "installed daa detect found a model outside the prefix"; exit 1
fi
grep -q "no synthetic model found" "$outside/none.txt" || { echo "unexpected error: $(cat "$outside/none.txt")"; exit 1; }
mv "$prefix/share/daa/models.off" "$prefix/share/daa/models"

cmake -S "$here/consumer" -B "$work/cmake-build" -DCMAKE_PREFIX_PATH="$prefix" >/dev/null
cmake --build "$work/cmake-build" >/dev/null
LD_LIBRARY_PATH="$prefix/lib" "$work/cmake-build/consumer"
LD_LIBRARY_PATH="$prefix/lib" "$work/cmake-build/detect_consumer"

PKG_CONFIG_PATH="$prefix/lib/pkgconfig" c++ "$here/consumer/main.cpp" -o "$work/pc-consumer" \
  $(PKG_CONFIG_PATH="$prefix/lib/pkgconfig" pkg-config --cflags --libs daa) -Wl,-rpath,"$prefix/lib"
"$work/pc-consumer"
PKG_CONFIG_PATH="$prefix/lib/pkgconfig" c++ "$here/consumer/detect_main.cpp" -o "$work/pc-detect-consumer" \
  $(PKG_CONFIG_PATH="$prefix/lib/pkgconfig" pkg-config --cflags --libs daa-detect daa-synth) -Wl,-rpath,"$prefix/lib"
"$work/pc-detect-consumer"
echo "install consumer: ok"
