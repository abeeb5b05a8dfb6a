#!/usr/bin/env bash
# CI smoke test of `daa bench`: tiny frames, one repetition, every kernel, every peer; checks
# that results.json is well formed and complete (every record has every field, every kernel
# and backend shows up, the summary and the plot exist). No timing is asserted.
#   usage: bash test_bench.sh DAA_BINARY DATA_DIR
set -euo pipefail
daa="$1"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT

# bad usage is exit status 2 with one line naming the option
if "$daa" bench --sizes 0x5 --out "$out/bad" 2>"$out/err"; then echo "FAIL: --sizes 0x5 accepted"; exit 1; fi
grep -q -- "--sizes" "$out/err" || { echo "FAIL: error does not name --sizes"; cat "$out/err"; exit 1; }
set +e; "$daa" bench --kernels nope --out "$out/bad" 2>/dev/null; rc=$?; set -e
[ "$rc" = 2 ] || { echo "FAIL: --kernels nope gave status $rc, want 2"; exit 1; }

"$daa" bench --sizes 48x40,17x13 --types u8,f32 --iterations 2 --repetitions 1 --warmup 0 --fits 4 \
  --stream-frames 3 --out "$out/run" 2>"$out/progress"
grep -q "daa bench \[" "$out/progress" || { echo "FAIL: no progress lines on stderr"; exit 1; }
[ -s "$out/run/summary.md" ] || { echo "FAIL: no summary.md"; exit 1; }
python3 - "$out/run/throughput.png" <<'PY'
import sys
with open(sys.argv[1], "rb") as f:
    assert f.read(8) == b"\x89PNG\r\n\x1a\n", "throughput.png is not a PNG"
PY

python3 - "$out/run/results.json" "$daa" <<'PY'
import json, subprocess, sys
doc = json.load(open(sys.argv[1]))
fields = doc["record_fields"]
for key in ("schema", "machine", "bandwidth", "records"):
    assert key in doc, f"results.json lacks {key}"
for key in ("cpu_model", "logical_cores", "memory_bytes", "compiler", "build_type"):
    assert key in doc["machine"], f"machine lacks {key}"
assert doc["bandwidth"]["floor_gbps"] > 0, "no bandwidth measured"
recs = doc["records"]
assert recs, "no records"
for r in recs:
    missing = [f for f in fields if f not in r]
    assert not missing, f"record {r.get('kernel')}/{r.get('backend')} lacks {missing}"
    assert r["status"] in ("ok", "error", "unavailable"), r["status"]
    if r["status"] == "ok" and r["kernel"] != "backend":
        assert r["device_ms"]["median"] >= 0 and r["repetitions"] >= 1, r
        assert r["first_run"]["first_call_ms"] >= 0, r
        assert r["work"] > 0 and r["throughput"] is not None, r
        assert isinstance(r["machine"], dict) and r["machine"]["cpu_model"] == doc["machine"]["cpu_model"]
        assert r["device"]["name"], f"{r['backend']}: no device named"  # opencv-ocl: a real OpenCL device
        if not r["peer"]:
            assert r["memory"]["device_peak_bytes"] is not None, r
    if r["status"] != "ok":
        assert r["error"], f"{r['kernel']}/{r['backend']}: status {r['status']} without a reason"

info = json.loads(subprocess.run([sys.argv[2], "info", "--json"], capture_output=True, check=True, text=True).stdout)
available = [b["name"] for b in info["backends"] if b["available"]]
kernels = {"morph", "select", "fit", "flow", "pipeline", "stream"}
for b in available:
    for k in kernels:
        got = [r for r in recs if r["backend"] == b and r["kernel"] == k]
        assert got, f"no {k} record for backend {b}"
    # K1 and K2 exist on every backend: they must measure, not fail
    for r in recs:
        if r["backend"] == b and r["kernel"] in ("morph", "select"):
            assert r["status"] == "ok", f"{r['kernel']} on {b}: {r['error']}"
for peer in ("opencv-cpu", "opencv-ocl", "plain-loop", "eigen-lm", "pyoptflow"):
    assert any(r["backend"] == peer and r["peer"] for r in recs), f"no record of peer {peer}"
for r in recs:
    if r["peer"] and r["kernel"] == "morph" and r["status"] == "ok" and r["accuracy"] is not None:
        assert r["accuracy"]["matches_reference"], f"peer {r['backend']} K1 differs from the reference"
sizes = {(r["width"], r["height"]) for r in recs if r["kernel"] == "morph"}
assert sizes == {(48, 40), (17, 13)}, sizes
print(f"ok: {len(recs)} records, {sum(r['status'] == 'ok' for r in recs)} measured")
PY
echo "PASS test_bench"
