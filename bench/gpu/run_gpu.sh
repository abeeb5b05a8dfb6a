#!/usr/bin/env bash
# bench/gpu/run_gpu.sh - build daa-kernels on an NVIDIA GPU machine with no network and run
# `daa bench` on the GPU-capable backends, printing a short table.
#
# UNTESTED: no GPU machine was lent to the session that wrote it (see bench/README.md).
#
# Two steps:
#   1. Here, with network (Debian/Ubuntu with apt):   bench/gpu/run_gpu.sh fetch [DEBS_DIR]
#      Downloads the .deb files the build needs beyond what a CUDA image has (OpenCV, Eigen,
#      nlohmann-json, GoogleTest, OpenCL and Vulkan loaders and headers, glslang, spirv-tools,
#      and their dependency closure minus the base system) into DEBS_DIR (default .gpu-debs,
#      add it to .git/info/exclude and carry it to the GPU machine).
#   2. There, without network:                         bench/gpu/run_gpu.sh run [DEBS_DIR] [OUT]
#      Unpacks the .debs into a private prefix (never into /), builds with CMake (Ninja if
#      present) against it, checks that OpenCL and Vulkan see the NVIDIA driver, and runs
#      `daa bench` for every available backend except the CPU-only reference, writing
#      results.json, summary.md and throughput.png to OUT (default $OUT or bench/results/gpu-<card>).
#
# Environment: DAA_GPU_SIZES (default 4,8,12,16,aircraft), DAA_GPU_BUDGET (default 0.5 s),
# DAA_GPU_ITERATIONS (default 10,50,200), DAA_GPU_BACKENDS (default: every available but reference).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
mode="${1:-run}"
debs="${2:-$here/.gpu-debs}"

# What the top CMakeLists and the backends need, beyond a compiler, CMake and CUDA.
PACKAGES=(libopencv-dev libeigen3-dev nlohmann-json3-dev libgtest-dev
          ocl-icd-libopencl1 ocl-icd-opencl-dev opencl-headers clinfo
          libvulkan1 libvulkan-dev glslang-tools spirv-tools vulkan-tools)
# Present on any CUDA image (and must not be replaced by older copies).
BASE_RE='^(libc6|libc-bin|libgcc-s1|libstdc\+\+6|libgomp1|zlib1g|libzstd1|liblzma5|libbz2-1.0|libcrypt1|libselinux1|libpcre2-8-0|libtinfo6|debconf|dpkg|perl-base|tar|coreutils|bash|gcc-.*-base|libssl3|libudev1|libsystemd0|libcap2|libgpg-error0|libgcrypt20|liblz4-1|libdb5.3|libaudit1|libaudit-common|libcap-ng0|libmd0|libsemanage.*|libsepol2|debianutils|init-system-helpers|sensible-utils|mawk|base-files|libacl1|libattr1|ucf)$'

if [ "$mode" = fetch ]; then
  mkdir -p "$debs"
  closure=$(apt-cache depends --recurse --no-recommends --no-suggests --no-conflicts --no-breaks \
              --no-replaces --no-enhances "${PACKAGES[@]}" | grep -v '^ ' | grep -v '[<>:]' | sort -u |
            grep -Ev "$BASE_RE")
  (cd "$debs" && apt-get download $closure)
  echo "run_gpu.sh: $(ls "$debs"/*.deb | wc -l) packages, $(du -sh "$debs" | cut -f1) in $debs"
  echo "run_gpu.sh: the device tool carries 64 MiB at most; if this is more, build OpenCV's"
  echo "            dependency closure down (e.g. drop libopencv-dev's video/contrib modules)"
  exit 0
fi

[ "$mode" = run ] || { echo "usage: run_gpu.sh fetch|run [DEBS_DIR] [OUT]" >&2; exit 2; }
out="${3:-${OUT:-}}"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader || echo "run_gpu.sh: no nvidia-smi"
card="$(nvidia-smi --query-gpu=name --format=csv,noheader 2>/dev/null | head -1 | tr ' ' '-' || echo gpu)"
[ -n "$out" ] || out="$here/bench/results/gpu-$card"

# 1. a private prefix from the carried .debs
prefix=/tmp/daa-gpu-prefix
if [ -d "$debs" ]; then
  mkdir -p "$prefix"
  for f in "$debs"/*.deb; do dpkg-deb -x "$f" "$prefix"; done
fi
arch_lib="$prefix/usr/lib/x86_64-linux-gnu"
export PATH="$prefix/usr/bin:$PATH"
export LD_LIBRARY_PATH="$arch_lib:$prefix/usr/lib:${LD_LIBRARY_PATH:-}"
export CMAKE_PREFIX_PATH="$prefix/usr:${CMAKE_PREFIX_PATH:-}"
export PKG_CONFIG_PATH="$arch_lib/pkgconfig:$prefix/usr/share/pkgconfig:${PKG_CONFIG_PATH:-}"
# The NVIDIA driver's OpenCL ICD and Vulkan ICD: the loaders look in /etc by default; point
# them at the driver's folder where the image mounts it elsewhere.
for d in /etc/OpenCL/vendors /usr/local/nvidia/etc/OpenCL/vendors /usr/share/OpenCL/vendors; do
  [ -f "$d/nvidia.icd" ] && export OCL_ICD_VENDORS="$d" && break
done
if [ -z "${OCL_ICD_VENDORS:-}" ]; then  # make one from the driver's library
  lib=$(ldconfig -p | awk '/libnvidia-opencl.so.1/{print $NF; exit}')
  [ -n "$lib" ] && mkdir -p /tmp/daa-icd && echo "$lib" >/tmp/daa-icd/nvidia.icd && export OCL_ICD_VENDORS=/tmp/daa-icd
fi
for f in /usr/share/vulkan/icd.d/nvidia_icd.json /etc/vulkan/icd.d/nvidia_icd.json \
         /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json; do
  [ -f "$f" ] && export VK_DRIVER_FILES="$f" && break
done
echo "run_gpu.sh: OCL_ICD_VENDORS=${OCL_ICD_VENDORS:-unset} VK_DRIVER_FILES=${VK_DRIVER_FILES:-unset}"
command -v clinfo >/dev/null && clinfo -l || true
command -v vulkaninfo >/dev/null && vulkaninfo --summary 2>/dev/null | grep -E "deviceName|driverVersion" || true

# 2. build (Release, the benchmark's own build type)
build=/tmp/daa-gpu-build
gen=(); command -v ninja >/dev/null && gen=(-G Ninja)
cmake -S "$here" -B "$build" "${gen[@]}" -DCMAKE_BUILD_TYPE=Release -DDAA_BUILD_TESTS=OFF \
      -DCMAKE_PREFIX_PATH="$prefix/usr" -DOpenCL_INCLUDE_DIR="$prefix/usr/include" \
      -DOpenCL_LIBRARY="$arch_lib/libOpenCL.so" -DVulkan_INCLUDE_DIR="$prefix/usr/include" \
      -DVulkan_LIBRARY="$arch_lib/libvulkan.so" \
      -DVulkan_GLSLANG_VALIDATOR_EXECUTABLE="$prefix/usr/bin/glslangValidator"
cmake --build "$build" --parallel "$(nproc)"
if ldd "$build/daa" | grep -q "not found"; then
  echo "run_gpu.sh: libraries missing at run time:"; ldd "$build/daa" | grep "not found"
fi
"$build/daa" info

# 3. the benchmark: every available backend but the scalar reference (hours at 16 MP)
backends="${DAA_GPU_BACKENDS:-$("$build/daa" info --json | python3 -c '
import json, sys
print(",".join(b["name"] for b in json.load(sys.stdin)["backends"] if b["available"] and b["name"] != "reference"))')}"
[ -n "$backends" ] || { echo "run_gpu.sh: no accelerated backend is available here"; exit 1; }
"$build/daa" bench --backends "$backends" --sizes "${DAA_GPU_SIZES:-4,8,12,16,aircraft}" \
  --iterations "${DAA_GPU_ITERATIONS:-10,50,200}" --budget "${DAA_GPU_BUDGET:-0.5}" \
  --peers opencv,opencv-ocl,loop,eigen --out "$out"

# 4. the short table: best device throughput per kernel and backend at the largest size
python3 - "$out/results.json" <<'PY'
import json, sys
doc = json.load(open(sys.argv[1]))
rows = {}
for r in doc["records"]:
    if r["status"] != "ok" or r["throughput"] is None or r["kernel"] in ("stream", "backend"):
        continue
    key = (r["kernel"], r["backend"])
    if key not in rows or r["megapixels"] > rows[key]["megapixels"] or (
            r["megapixels"] == rows[key]["megapixels"] and r["throughput"] > rows[key]["throughput"]):
        rows[key] = r
print(f"{'kernel':9} {'backend':14} {'device':34} {'size':9} {'type':4} {'throughput':>22} {'floor%':>7}")
for (k, b), r in sorted(rows.items()):
    dev = (r["device"] or {}).get("name", "")[:34]
    ff = r["floor_fraction"]
    print(f"{k:9} {b:14} {dev:34} {r['size']:9} {r['type'] or '':4} "
          f"{r['throughput']:14.4g} {r['throughput_unit']:>7} {100 * ff if ff else 0:7.1f}")
PY
echo "run_gpu.sh: results in $out"
