#!/usr/bin/env bash
# Installs the build into a fresh prefix, then builds the consumer with find_package(daa)
# and with pkg-config, runs both, and runs the installed daa tool.
set -euo pipefail
build="$1"; work="$2"
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
rm -rf "$work"; mkdir -p "$work"
prefix="$work/prefix"
cmake --install "$build" --prefix "$prefix" >/dev/null
for f in include/daa/daa.h include/daa/context.h bin/daa lib/cmake/daa/daaConfig.cmake lib/pkgconfig/daa.pc; do
  [ -e "$prefix/$f" ] || { echo "missing after install: $f"; exit 1; }
done
ls "$prefix"/lib/libdaa.so* >/dev/null
if [ -e "$prefix/include/daa/../backend.h" ] || ls "$prefix/include" | grep -qv '^daa$'; then
  echo "install leaked internal headers: $(ls "$prefix/include")"; exit 1
fi
"$prefix/bin/daa" info | grep -q reference

cmake -S "$here/consumer" -B "$work/cmake-build" -DCMAKE_PREFIX_PATH="$prefix" >/dev/null
cmake --build "$work/cmake-build" >/dev/null
LD_LIBRARY_PATH="$prefix/lib" "$work/cmake-build/consumer"

PKG_CONFIG_PATH="$prefix/lib/pkgconfig" c++ "$here/consumer/main.cpp" -o "$work/pc-consumer" \
  $(PKG_CONFIG_PATH="$prefix/lib/pkgconfig" pkg-config --cflags --libs daa) -Wl,-rpath,"$prefix/lib"
"$work/pc-consumer"
echo "install consumer: ok"
