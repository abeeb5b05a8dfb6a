#!/usr/bin/env bash
# No frame source holds more than a few frames: `daa detect` over a long input peaks at about
# the RSS of a short one. Each source (synth:, image sequence, video) runs over 30 frames and
# over 130 frames of 640x480 u8 (300 KiB each); the peak may grow by at most 10 frames'
# bytes. The runs use the reference backend (single-threaded, so its peak is repeatable: with
# halide's thread pool the peak varied by +-6 MiB between runs) and the short run is past the
# heap's warm-up, so the difference is what a source keeps per frame: one that kept every frame
# (the synth: source did) grows by ~30 MiB.
set -euo pipefail
daa="$1"
. "$(dirname "$0")/lib.sh"
cd "$work"

frame_kib=300
allowed_kib=$((10 * frame_kib))
size="width=640,height=480,targets=3"

# peak_kib ARGS...: peak RSS in KiB of `daa detect --method cascade --model none ARGS`.
peak_kib() {
  python3 - "$daa" "$@" <<'EOF'
import resource, subprocess, sys
daa, args = sys.argv[1], sys.argv[2:]
r = subprocess.run([daa, "detect", "--backend", "reference", "--method", "cascade", "--model", "none", "--quiet",
                    "-o", "d.jsonl"] + args,
                   stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
if r.returncode != 0:
    sys.exit("daa detect " + " ".join(args) + " failed: " + r.stderr)
print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
EOF
}

# check NAME SHORT_KIB LONG_KIB
check() {
  local growth=$(($3 - $2))
  echo "$1: peak RSS $2 KiB over 30 frames, $3 KiB over 130 frames (growth $growth KiB, allowed $allowed_kib)"
  [ "$growth" -le "$allowed_kib" ] || fail "$1 source holds frames: peak RSS grew by $growth KiB over 100 more frames"
}

# short_kib ARGS...: the larger peak of two short runs. One short run under CI's parallel load
# once peaked 4.7 MiB below its usual (75.2 against 78.4-79.9 MiB in every other run here),
# which read as growth; a source that keeps its frames grows by ~30 MiB either way.
short_kib() {
  local a b
  a="$(peak_kib "$@")"
  b="$(peak_kib "$@")"
  echo $((a > b ? a : b))
}

# synth: the frame count is part of the source, so each run gets its own spec.
check synth "$(short_kib "synth:frames=30,$size")" "$(peak_kib "synth:frames=130,$size")"

# An image sequence of the same scene, and a video of it (MJPG, written by --annotate).
"$daa" synth --width 640 --height 480 --frames 130 --targets 3 -o seq >/dev/null 2>&1
check sequence "$(short_kib --frames 30 'seq/frame_%04d.png')" "$(peak_kib 'seq/frame_%04d.png')"
"$daa" detect --backend reference --method cascade --model none --quiet -o a.jsonl --annotate clip.avi 'seq/frame_%04d.png' >/dev/null
[ -s clip.avi ] || fail "no video written by --annotate clip.avi"
check video "$(short_kib --frames 30 clip.avi)" "$(peak_kib clip.avi)"
[ "$(wc -l < d.jsonl)" -eq 130 ] || fail "the video run read $(wc -l < d.jsonl) frames, expected 130"
echo "PASS"
